# The full State run: 3 seeds, every arm, sized to finish in about an hour on 2 cores (2 workers).
# Step counts: ICVF 10k steps (the paper: 250k), IQL 15k gradient steps (evaluated every 5k).
name: embodiment_swap_state
seeds: [0, 1, 2]
arms: [none, icvf_same, icvf_cross, oracle, bc_expert]
cache_dir: results/cache/embodiment_swap
workers: 2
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
  steps: 15000
  eval_interval: 5000
  eval_episodes: 50       # TestLayout seeds 10,000,000+, used by no dataset
  mode: regularised       # the paper's XMagical setting: one shared encoder, actor gradient stopped,
  placement: shared       # finetuned with alpha x the ICVF loss on the passive data
  alpha: 10.0
  net_arch: {pi: [512, 512, 512], qf: [256, 256], vf: [256, 256]}
  iql: {learning_rate: 0.001, actor_lr_schedule: cosine}
