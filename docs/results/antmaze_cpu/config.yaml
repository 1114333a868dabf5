name: antmaze_cpu
datasets:
- antmaze-medium-diverse
- antmaze-large-diverse
seeds:
- 0
- 1
- 2
arms:
- none
- icvf
- oracle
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
  maze_steps:
    Large: 50000
cache_dir: results/cache/maze
workers: 2
code:
  data: 97d35fa2ca66
  pretrain: 275f3d7e9190
  downstream: c6723f6f8c17
