name: atari_headroom_frozen_s101
games:
- Pong
seeds:
- 101
arms:
- none
- oracle
videos:
  video_dir: null
  manifest: null
  videos: 3
  frames: 20000
  size:
  - 320
  - 240
  fps: 30.0
  corruptions: null
  epsilon: 0.1
  seed: 1000
labelled:
  transitions: 100000
  epsilon: 0.3
  seed: 0
  replay_dir: null
  replay_checkpoints: null
  oracle_transitions: 200000
pretrain:
  preset: image
  steps: 3000
  icvf: {}
  per_seed: false
  seed: 100
  shared:
    batch_size: 32
    learning_rate: 0.0001
downstream:
  steps: 20000
  eval_interval: 5000
  eval_episodes: 10
  eval_seed: 20000000
  max_episode_steps: 3000
  sticky_actions: true
  mode: finetuned
  alpha: 10.0
  net_arch:
  - 256
  n_quantiles: 50
  cql:
    batch_size: 32
    learning_rate: 0.001
    target_update_interval: 1000
    cql_alpha: 4.0
    n_step: 3
  standardize_features: true
  standardize_frames: 2000
  arm_settings:
    none:
      mode: frozen
    oracle:
      mode: frozen
  rlv: {}
probe:
  frames: 5000
  test_fraction: 0.3
  seed: 20000000
  ridge: 1.0
cache_dir: results/cache/atari
workers: 2
code:
  data: dcebd075ff6c
  pretrain: 844fff8b415a
  downstream: 1d93ff5227ba
