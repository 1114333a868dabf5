# The State run's settings and evaluation seeds (0-2, 50 episodes from 10,000,000) for the placement the
# seed-100 scout chose (docs/results/embodiment_swap_raw_scout): the paper's shared encoder, every head reading
# [s, phi(s)] with phi frozen, against `none` (which repeats the State run's own `none` units). 6 units of
# about 4.5 min each; the ICVF checkpoint is the State run's (seed 0, 10k steps).
name: embodiment_swap_state_raw
seeds: [0, 1, 2]
arms: [none, icvf_cross_raw]
cache_dir: results/cache/embodiment_swap
workers: 1
data:
  obs: State
  state_layout: shared
  frames: 150000          # per embodiment, as the paper: 1/3 expert, 2/3 suboptimal (the noisy expert)
  expert_fraction: 0.3333333333
  experts: {Gripper: reactive}   # the memoryless expert, whose actions a network can clone
  noise_std: 0.3
  pause_prob: 0.1
pretrain:
  preset: state           # separate 2 x 256 MLPs for phi, psi, T (the release's state config)
  steps: 10000
  per_seed: false         # one pre-training (seed 0) serves the three downstream seeds, to fit the time
downstream:
  transitions: 10000      # labelled Gripper transitions, uniform from its 150k
  steps: 5000
  eval_interval: 2500
  eval_episodes: 50       # TestLayout seeds 10,000,000+, used by no dataset
  mode: frozen
  placement: v_only
  net_arch: {pi: [512, 512, 512], qf: [256, 256], vf: [256, 256]}
  iql: {learning_rate: 0.001, actor_lr_schedule: cosine, temperature: 1.0}
  arm_settings:
    oracle: {steps: 8000}
    icvf_cross_raw: {placement: shared, raw_state: true}   # V, Q and the actor read [s, phi(s)]
