name: embodiment_swap_pixels_headroom
seeds:
- 100
arms:
- none
- oracle
data:
  obs: Pixels
  view: Ego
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
  steps: 10000
  eval_interval: 2500
  eval_episodes: 25
  eval_seed: 20000000
  mode: frozen
  placement: v_only
  alpha: 10.0
  net_arch:
    pi:
    - 256
    - 256
    qf:
    - 256
    - 256
    vf:
    - 256
    - 256
  iql:
    learning_rate: 0.001
    actor_lr_schedule: cosine
    temperature: 0.0
    train_critic: false
  arm_settings: {}
  algo: iql
  cqlsac: {}
  encoder: null
  encoder_kwargs: {}
  actor: deterministic
  n_components: 5
cache_dir: results/cache/embodiment_swap
workers: 1
probe_episodes: 500
