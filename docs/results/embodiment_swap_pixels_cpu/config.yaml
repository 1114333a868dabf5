name: embodiment_swap_pixels_cpu
seeds:
- 0
- 1
- 2
arms:
- bc_subsample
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
cache_dir: results/cache/embodiment_swap
workers: 2
probe_episodes: 500
