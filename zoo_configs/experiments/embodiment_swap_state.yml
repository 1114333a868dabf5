# The full State run: 3 seeds, every arm, sized to finish in about 80 minutes on 2 cores (2 workers).
# Step counts: ICVF 10k steps (the paper: 250k); IQL 5k gradient steps for the arms compared (evaluated
# every 2.5k; the learning curves of a 15k-step calibration run had flattened by 5k), 8k for the oracle
# and behaviour cloning, which learn from 5-15x more data. On 2 cores a regularised IQL step (with the ICVF
# loss on a passive batch) runs at about 6-8 steps/s, a plain one at about 17-22, one thread per worker.
name: embodiment_swap_state
seeds: [0, 1, 2]
arms: [none, icvf_same, icvf_cross, icvf_cross_frozen, oracle, bc_expert]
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
  steps: 5000
  eval_interval: 2500
  eval_episodes: 50       # TestLayout seeds 10,000,000+, used by no dataset
  mode: regularised       # the paper's XMagical setting: one shared encoder, actor gradient stopped,
  placement: shared       # finetuned with alpha x the ICVF loss on the passive data
  alpha: 10.0
  net_arch: {pi: [512, 512, 512], qf: [256, 256], vf: [256, 256]}
  iql: {learning_rate: 0.001, actor_lr_schedule: cosine}
  arm_settings:
    icvf_cross_frozen: {mode: frozen}    # the same checkpoint, frozen (an ablation reported beside)
    oracle: {steps: 8000}
    bc_expert: {steps: 8000}
