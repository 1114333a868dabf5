name: embodiment_swap_state_raw
seeds:
- 0
- 1
- 2
arms:
- none
- icvf_cross_raw
data:
  obs: State
  variant: TestLayout
  state_layout: shared
  render_size: 64
  frames: 150000
  expert_fraction: 0.3333333333
  experts:
    Gripper: reactive
  noise_std: 0.3
  pause_prob: 0.1
  seed: 0
pretrain:
  preset: state
  steps: 10000
  icvf: {}
  per_seed: false
  seed: null
downstream:
  transitions: 10000
  steps: 5000
  eval_interval: 2500
  eval_episodes: 50
  eval_seed: 10000000
  mode: frozen
  placement: v_only
  alpha: 10.0
  net_arch:
    pi:
    - 512
    - 512
    - 512
    qf:
    - 256
    - 256
    vf:
    - 256
    - 256
  iql:
    learning_rate: 0.001
    actor_lr_schedule: cosine
    temperature: 1.0
  arm_settings:
    oracle:
      steps: 8000
    icvf_cross_raw:
      placement: shared
      raw_state: true
cache_dir: results/cache/embodiment_swap
workers: 1
probe_episodes: 500
