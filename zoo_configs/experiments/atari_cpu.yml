# Pong and Breakout on 2 CPU cores, sized to under 2.5 hours from rates measured on one shared core (the run
# took 104 min on 2 cores shared with other jobs: docs/results/atari_cpu)
# (python scripts/atari_from_videos.py ... and the probe script of the note: corrupted video written and
# ingested ~220 video frames/s, controller collection ~700 steps/s, ICVF Nature-CNN pre-training at batch
# 32 ~3-5 steps/s, CQL QR-DQN at batch 32 with 50 quantiles ~8-12 steps/s finetuned, ~22-33 frozen and
# ~2-3 with the ICVF regulariser, 10 evaluation episodes ~20-60 s):
#   data 2 games x (60k video frames, 100k + 5k transitions)   ~   700 core-s
#   pre-train 2 x 3k steps (one per game serves both seeds)     ~ 1,300 core-s
#   CQL QR-DQN 4 units x 4k steps per arm                       ~ 1,600 (none) + 6,400 (icvf) + 550 (frozen)
#   evaluations 12 units x 3 x 10 episodes                      ~ 1,500 core-s
# The paper's sizes are in atari_paper.yml; 4k gradient steps (about 1.3 passes over the 100k transitions)
# is where a CPU run stops, and the learning curves show where it stands then. Settings are the paper's
# (alpha 10) and the library's CQL QR-DQN defaults but a learning rate of 1e-4; none were tuned.
name: atari_cpu
games: [Pong, Breakout]
seeds: [0, 1]
arms: [none, icvf, icvf_frozen]
videos: {videos: 3, frames: 20000, size: [320, 240], epsilon: 0.1, seed: 1000}
labelled: {transitions: 100000, epsilon: 0.3, seed: 0}
pretrain:
  steps: 3000
  shared: {batch_size: 32, learning_rate: 1.0e-4}
downstream:
  steps: 4000
  eval_interval: 2000
  eval_episodes: 10
  max_episode_steps: 3000
  mode: regularised
  alpha: 10.0
  n_quantiles: 50
  cql: {batch_size: 32, learning_rate: 1.0e-4, target_update_interval: 1000, cql_alpha: 4.0}
probe: {frames: 5000, test_fraction: 0.3}
cache_dir: results/cache/atari
workers: 2
