name: antmaze_dims_cpu
datasets:
- antmaze-medium-diverse
seeds:
- 1
arms:
- icvf_d4
- icvf_d32
- icvf
data:
  transitions: 1000000
  episode_steps: 1000
  seed: 0
  collect: {}
pretrain:
  preset: state
  steps: 10000
  icvf: {}
  per_seed: false
  seed: 0
downstream:
  transitions: 250000
  steps: 30000
  eval_interval: 10000
  eval_episodes: 50
  eval_seed: 10000000
  eval_deterministic: true
  goal_cells:
    Medium:
    - 3
    - 3
    Large:
    - 3
    - 3
  start_cell:
  - 1
  - 1
  mode: regularised
  placement: v_only
  alpha: 100.0
  net_arch:
  - 256
  - 256
  iql:
    expectile: 0.9
    temperature: 10.0
  arm_settings: {}
  maze_steps: {}
cache_dir: results/cache/maze
workers: 1
code:
  data: 97d35fa2ca66
  pretrain: 275f3d7e9190
  downstream: c6723f6f8c17
