# Smoke run of the embodiment swap with the paper's XMagical learner: CQLSAC (continuous actions) in place of
# IQL, one encoder shared by critic and actor (the actor reads it detached), initialised from phi in the
# representation arms; every stage, tiny sizes. The bc arm stays IQL's actor at temperature 0 (behaviour
# cloning does not depend on the RL learner); CQLSAC has no V, so placement shared is its only placement.
name: embodiment_swap_cqlsac_smoke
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
  algo: cqlsac
  cqlsac: {cql_alpha: 5.0, cql_n_actions: 10}
  transitions: 1000
  steps: 400
  eval_interval: 200
  eval_episodes: 5
  mode: regularised
  placement: shared
  alpha: 10.0
  net_arch: {pi: [64, 64], qf: [64, 64], vf: [64, 64]}   # vf: the bc arm's (IQL's) only
  arm_settings:
    icvf_cross_frozen: {mode: frozen}
    icvf_cross_raw: {mode: frozen, raw_state: true}   # every head reads [s, phi(s)]
    bc_expert: {steps: 600}
