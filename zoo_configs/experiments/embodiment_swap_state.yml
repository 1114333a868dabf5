# The full State run: 3 seeds, every representation method, on 2 cores (2 workers).
# Settings, chosen on downstream seed 100 (evaluation episodes 20,000,000+; docs/results/embodiment_swap_ablation):
# IQL temperature 1 (the oracle reaches 0.75 there, against 0.25 at the library's default 3, so the
# comparison has headroom) and the representation in V(s) only (Q and the actor read the raw state; the
# shared encoder was worst on seed 100). Every representation is frozen, one mode for every method: a
# regularised unit (the method's loss on a passive batch each step) costs about 2.7x a frozen one, which
# with 8 methods x 3 seeds does not fit a session; the regularised ICVF at these settings is in
# docs/results/embodiment_swap_state_t1 (seed 0: 0.067 against none's 0.073).
# Step counts: every pre-training 10k steps (the paper: 250k), one pre-training (seed 0) per arm serving
# the three downstream seeds; IQL 5k steps evaluated every 2.5k, 8k for the oracle.
# Behaviour cloning on the expert data (the ceiling, independent of these settings) is in the
# temperature-3 run: 0.802 +- 0.055.
# Measured on 2 cores, one thread per worker (this run's logs and unit files): collection 78 s, the eight
# pre-trainings about 32 min (the ICVF's 12-14 min each, the others 4-6), a frozen or plain IQL unit with its two
# evaluations 4-4.5 min, an oracle unit 6.5; about 117 min in all. The units run seed by seed.
# The previous run (temperature 3, shared encoder, regularised) is docs/results/embodiment_swap_state_t3.
name: embodiment_swap_state
seeds: [0, 1, 2]
arms: [none, bc_subsample, icvf_cross, icvf_same, vip_cross, cpc_cross, curl_cross, apv_cross, rlv_cross, oracle, vip_same, cpc_same, rlv_same]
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
  mode: frozen
  placement: v_only
  net_arch: {pi: [512, 512, 512], qf: [256, 256], vf: [256, 256]}
  iql: {learning_rate: 0.001, actor_lr_schedule: cosine, temperature: 1.0}
  arm_settings:
    oracle: {steps: 8000}
