name: embodiment_swap_pixels_headroom
seeds:
- 100
arms:
- oracle
data:
  obs: Pixels
  variant: TestLayout
  state_layout: shared
  render_size: 48
  frames: 150000
  expert_fraction: 0.3333333333
  experts:
    Gripper: reactive
  noise_std: 0.3
  pause_prob: 0.1
  seed: 0
pretrain:
  preset: image
  steps: 20000
  icvf:
    encoder: nature
    augmentation:
      pad: 4
  methods: {}
  per_seed: false
  seed: null
downstream:
  transitions: 10000
  steps: 20000
  eval_interval: 5000
  eval_episodes: 25
  eval_seed: 20000000
  mode: frozen
  placement: shared
  alpha: 10.0
  net_arch:
    pi:
    - 256
    - 256
    qf:
    - 256
    - 256
  iql: {}
  arm_settings: {}
  algo: cqlsac
  cqlsac:
    batch_size: 64
    learning_rate: 0.0003
    cql_alpha: 5.0
    cql_n_actions: 10
cache_dir: results/cache/embodiment_swap
workers: 1
probe_episodes: 500
