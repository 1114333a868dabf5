# Smoke run of the embodiment swap (a test runs it; `make demo` runs it): every stage, tiny sizes.
name: embodiment_swap_smoke
seeds: [0, 1]
arms: [none, icvf_same, icvf_cross, icvf_cross_frozen, icvf_cross_raw, oracle, bc_expert]
cache_dir: results/cache/embodiment_swap
workers: 1
probe_episodes: 20
data:
  obs: State
  state_layout: shared
  frames: 3000            # per embodiment: 1/3 expert, 2/3 noisy expert
  experts: {Gripper: reactive}
pretrain:
  preset: state
  steps: 300
  per_seed: false
  icvf: {hidden_dims: [64, 64], batch_size: 128}
downstream:
  transitions: 1000
  steps: 400
  eval_interval: 200
  eval_episodes: 5
  mode: regularised
  placement: shared
  alpha: 10.0
  net_arch: {pi: [64, 64], qf: [64, 64], vf: [64, 64]}
  arm_settings:
    icvf_cross_frozen: {mode: frozen}
    icvf_cross_raw: {mode: frozen, raw_state: true}   # every head reads [s, phi(s)]
    bc_expert: {steps: 600}
