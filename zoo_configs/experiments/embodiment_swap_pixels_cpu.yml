# The Pixels variant on 2 CPU cores, for where the raw input is not already a compact state: 48 x 48 RGB frames
# (the smallest size SB3's Nature CNN takes is 36), a Nature CNN encoder for the ICVF and for IQL, and the State
# run's downstream settings (temperature 1, phi frozen in V(s)). It was sized from a 300-step probe to about
# 2 hours; the first full run measured more (2 workers on 2 cores, a third process beside them most of the time):
# collection of 4 x 150k frames 3 min, the two 20k-step pre-trainings 44 min side by side (about 7.6 steps/s
# each), one IQL unit of 5k steps with its two 50-episode evaluations 31-32 min (about 2.6 steps/s), the
# oracle's 8k steps 53 min. So the whole run (12 units) needs about 4.3 hours on 2 cores so shared, and a session
# that gives it 2 hours finishes one seed; the units resume from their checkpoints. The GPU-sized run is
# embodiment_swap_pixels.yml. `bc_subsample` (behaviour cloning on the same 10k labelled frames: IQL's actor
# with every weight 1) joined after the first 12 units, as the control that says whether any V's weighting helps.
name: embodiment_swap_pixels_cpu
seeds: [0, 1, 2]
arms: [none, bc_subsample, icvf_cross, icvf_same, oracle]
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
