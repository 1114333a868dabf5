# The Pixels run at the paper's sizes, for a GPU: 64 x 64 RGB frames, IMPALA encoder (the release's image
# config), the paper's XMagical setting downstream: CQLSAC with the encoder shared by the critics and the
# actor (the actor reads it detached), initialised from phi and regularised with the ICVF loss at alpha 10.
# On a CPU only its first steps are practical (`--set downstream.steps=...` and smaller sizes for a check).
name: embodiment_swap_pixels
seeds: [0, 1, 2]
arms: [none, icvf_same, icvf_cross, oracle, bc_expert]
cache_dir: results/cache/embodiment_swap
workers: 1
data:
  obs: Pixels
  render_size: 64
  frames: 150000          # per embodiment: 50k expert + 100k noisy-expert frames, stored once as uint8
  expert_fraction: 0.3333333333
  experts: {Gripper: reactive}
pretrain:
  preset: image           # IMPALA encoder, lr 5e-5, Adam eps 3.125e-4, batch 64
  steps: 250000
  per_seed: true
  icvf: {augmentation: {pad: 4}}
downstream:
  algo: cqlsac
  cqlsac: {batch_size: 64, learning_rate: 0.0003, cql_alpha: 5.0, cql_n_actions: 10}
  transitions: 10000
  steps: 100000
  eval_interval: 10000
  eval_episodes: 50
  mode: regularised
  placement: shared
  alpha: 10.0
  net_arch: {pi: [256, 256], qf: [256, 256], vf: [256, 256]}   # vf: the bc arm's IQL (and V-head probes)
