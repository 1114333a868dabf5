name: pointmaze_umaze_cpu
datasets:
- pointmaze-umaze
seeds:
- 0
- 1
- 2
arms:
- none
- icvf
- icvf_no_intent
- icvf_monolithic
- oracle
data:
  transitions: 1000000
  episode_steps: 1000
  seed: 0
  collect: {}
pretrain:
  preset: state
  steps: 5000
  icvf: {}
  per_seed: false
downstream:
  transitions: 250000
  steps: 5000
  eval_interval: 1000
  eval_episodes: 50
  eval_seed: 10000000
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
    temperature: 10.0
  arm_settings: {}
cache_dir: results/cache/maze
workers: 2
code:
  data: 97d35fa2ca66
  pretrain: ed5d39a35075
  downstream: 8f41cbefbf71
