# Headroom scout of the Pixels swap (issue: the swap where the paper ran it), before any representation arm:
# does a pixel learner reach >= 0.5 final eval_score on all 150k labelled Gripper frames (oracle), and >= 3x
# the learner on 10k of them (none)? Selection seed 100 only (never an evaluation seed). The base setting is the
# paper's XMagical learner: CQLSAC with one Nature CNN shared by both critics and the actor (the actor reads it
# detached), 48 x 48 frames, batch 64 (about 10 steps/s on one core, measured on a 200-step probe). Variants run
# as separate invocations with `--set` and their own --out, e.g. `--set downstream.cqlsac.learning_rate=1e-4`,
# `--set downstream.algo=iql`, `--set data.render_size=64`.
name: embodiment_swap_pixels_headroom
seeds: [100]
arms: [none, oracle]
cache_dir: results/cache/embodiment_swap
workers: 1
data:
  obs: Pixels
  render_size: 48
  frames: 150000          # per embodiment: 1/3 expert, 2/3 noisy expert, stored once as uint8
  expert_fraction: 0.3333333333
  experts: {Gripper: reactive}
pretrain:
  preset: image
  steps: 20000
  per_seed: false
  icvf: {encoder: nature, augmentation: {pad: 4}}
downstream:
  algo: cqlsac
  cqlsac: {batch_size: 64, learning_rate: 0.0003, cql_alpha: 5.0, cql_n_actions: 10}
  transitions: 10000
  steps: 20000
  eval_interval: 5000
  eval_episodes: 25
  eval_seed: 20000000     # TestLayout episodes no evaluation seed uses
  placement: shared
  mode: frozen
  net_arch: {pi: [256, 256], qf: [256, 256]}
