# Headroom first (issue: Atari from videos with headroom): what the labelled data allow, before any
# pre-training arm. Pong only, selection seed 100 (never an evaluation seed), evaluation episodes from
# 20,000,000. atari_cpu's data and settings except: 20k CQL QR-DQN steps (from 4k), n-step 3 returns
# (from 1), an oracle of 200k labelled transitions of the videos' player (from the videos' 30k), behaviour
# cloning (`bc`: the same network, cross-entropy on the labelled actions alone), and the learner that learns
# from these data on a CPU: the randomly initialised network frozen, its features standardised, a 256-unit
# hidden layer, learning rate 1e-3 (end to end at 1e-4 every arm plays one action after 20k steps:
# docs/results/atari_headroom/). Measured on 2 shared cores: ~400 s per 5k frozen steps with evaluation.
# Run: python scripts/atari_from_videos.py --config zoo_configs/experiments/atari_headroom.yml
# The end-to-end learner of the first scout: --set downstream.cql.learning_rate=0.0001
#   --set downstream.standardize_features=false --set "downstream.net_arch=[]" --set "downstream.arm_settings={}"
name: atari_headroom
games: [Pong]
seeds: [100]
arms: [bc, none, oracle]
videos: {videos: 3, frames: 20000, size: [320, 240], epsilon: 0.1, seed: 1000}
labelled: {transitions: 100000, epsilon: 0.3, seed: 0, oracle_transitions: 200000}
pretrain:
  steps: 3000
  shared: {batch_size: 32, learning_rate: 1.0e-4}
downstream:
  steps: 20000
  eval_interval: 5000
  eval_episodes: 10
  eval_seed: 20000000
  max_episode_steps: 3000
  mode: finetuned
  n_quantiles: 50
  net_arch: [256]
  standardize_features: true
  arm_settings: {bc: {mode: frozen}, none: {mode: frozen}, oracle: {mode: frozen}}
  cql: {batch_size: 32, learning_rate: 1.0e-3, target_update_interval: 1000, cql_alpha: 4.0, n_step: 3}
probe: {frames: 5000, test_fraction: 0.3}
cache_dir: results/cache/atari
workers: 2
