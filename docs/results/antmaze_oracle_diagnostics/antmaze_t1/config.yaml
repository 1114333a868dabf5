name: antmaze_t1
datasets:
- antmaze-medium-diverse
seeds:
- 100
arms:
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
  steps: 20000
  eval_interval: 10000
  eval_episodes: 20
  eval_seed: 20000000
  eval_deterministic: true
  goal_cells: {}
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
    temperature: 1.0
  arm_settings: {}
cache_dir: results/cache/maze
workers: 1
code:
  data: 97d35fa2ca66
  pretrain: b72c3f50986a
  downstream: 8f41cbefbf71
