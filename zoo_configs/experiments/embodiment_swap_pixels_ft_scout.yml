# Does finetuning phi with V recover what freezing it loses in Pixels? The Pixels CPU run's settings on
# selection seed 100 (25 episodes from 20,000,000), four arms: `none` (a Nature CNN trained from scratch with
# V, Q and the actor); `icvf_cross` as in the Pixels run (the sticks' ICVF, the run's shared seed-0
# checkpoint, frozen in V(s)); `icvf_cross_ft`, the same finetuned by V's loss; `icvf_cross_reg`, finetuned
# with alpha = 10 times the ICVF loss on the sticks' passive frames beside it (the paper's regulariser).
# The value-head probe (docs/results/value_head_probe) predicts that the frozen phi fits the return worse
# than an end-to-end CNN (held-out R^2 0.376 against 0.664) and the finetuned one as well as it (0.650), so
# `icvf_cross_ft` should reach about `none`, not above it.
name: embodiment_swap_pixels_ft_scout
seeds: [100]         # a selection seed: no evaluation seed chooses a setting
arms: [none, icvf_cross, icvf_cross_ft, icvf_cross_reg]
cache_dir: results/cache/embodiment_swap
workers: 1
data:
  obs: Pixels
  render_size: 48
  frames: 150000
  expert_fraction: 0.3333333333
  experts: {Gripper: reactive}
pretrain:
  preset: image
  steps: 20000
  per_seed: false
  seed: 0                 # the Pixels run's own checkpoint, not a second pre-training
  icvf: {encoder: nature, augmentation: {pad: 4}}
downstream:
  transitions: 10000
  steps: 5000
  eval_interval: 2500
  eval_episodes: 25
  eval_seed: 20000000     # selection episodes, never the evaluation ones
  mode: frozen
  placement: v_only
  net_arch: {pi: [512, 512, 512], qf: [256, 256], vf: [256, 256]}
  iql: {learning_rate: 0.001, actor_lr_schedule: cosine, temperature: 1.0}
  arm_settings:
    icvf_cross_ft: {mode: finetuned}   # phi in V(s), trained by V's loss
    icvf_cross_reg: {mode: regularised, alpha: 10.0}   # and by the ICVF loss on the passive frames
