# The Pixels variant sized for 2 CPU cores (about 2 hours with 2 workers; not yet run), for where the raw
# input is not already a compact state: 48 x 48 RGB frames (the smallest size SB3's Nature CNN takes is 36),
# a Nature CNN encoder for the ICVF and for IQL, and the State run's downstream settings (temperature 1,
# phi frozen in V(s)). Sized from rates measured on 2 cores with one thread per worker (a 300-step probe of
# this config): collection about 2,400 frames/s, ICVF pre-training about 11 steps/s (batch 64), IQL with a
# CNN about 8 steps/s with its evaluations. So: collection of 4 x 150k frames about 4 min, the two
# pre-trainings of 20k steps about 30 min each, 12 IQL units of 5k steps about 12 min each: about 210
# core-minutes, 105-120 min on 2 workers. The GPU-sized run is embodiment_swap_pixels.yml.
name: embodiment_swap_pixels_cpu
seeds: [0, 1, 2]
arms: [none, icvf_cross, icvf_same, oracle]
cache_dir: results/cache/embodiment_swap
workers: 2
data:
  obs: Pixels
  render_size: 48
  frames: 150000          # per embodiment: 1/3 expert, 2/3 noisy expert, stored once as uint8
  expert_fraction: 0.3333333333
  experts: {Gripper: reactive}
pretrain:
  preset: image           # lr 5e-5, Adam eps 3.125e-4, batch 64; the encoder set to Nature below
  steps: 20000
  per_seed: false
  icvf: {encoder: nature, augmentation: {pad: 4}}
downstream:
  transitions: 10000
  steps: 5000
  eval_interval: 2500
  eval_episodes: 50
  mode: frozen
  placement: v_only
  net_arch: {pi: [512, 512, 512], qf: [256, 256], vf: [256, 256]}
  iql: {learning_rate: 0.001, actor_lr_schedule: cosine, temperature: 1.0}
  arm_settings:
    oracle: {steps: 8000}
