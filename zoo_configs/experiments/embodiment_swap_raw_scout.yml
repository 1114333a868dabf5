# Does the actor gain from phi when it keeps the raw state? The State run's settings on selection seed 100
# (25 episodes from 20,000,000), three arms: `none`; `icvf_cross` as in the State run (phi frozen in V(s),
# Q and the actor on the raw state); `icvf_cross_raw`, the paper's shared placement with every head reading
# [s, phi(s)] (frozen). On seed 100 the shared encoder with phi alone scored 0.027 against none's 0.053
# (docs/results/embodiment_swap_ablation/t1_shared); the README's hypothesis is that phi loses the heading the
# actor needs, which [s, phi(s)] would restore.
name: embodiment_swap_raw_scout
seeds: [100]         # a selection seed: no evaluation seed chooses a setting
arms: [none, icvf_cross, icvf_cross_raw]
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
  per_seed: false
  seed: 0                 # the State run's own checkpoint (its seed 0), not a second pre-training
downstream:
  transitions: 10000      # labelled Gripper transitions, uniform from its 150k
  steps: 5000
  eval_interval: 2500
  eval_episodes: 25
  eval_seed: 20000000     # the selection episodes of docs/results/embodiment_swap_ablation
  mode: frozen
  placement: v_only
  net_arch: {pi: [512, 512, 512], qf: [256, 256], vf: [256, 256]}
  iql: {learning_rate: 0.001, actor_lr_schedule: cosine, temperature: 1.0}
  arm_settings:
    oracle: {steps: 8000}
    icvf_cross_raw: {placement: shared, raw_state: true}   # V, Q and the actor read [s, phi(s)]
