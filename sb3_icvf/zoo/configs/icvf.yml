# ICVF pre-training in rl-baselines3-zoo's layout: one section per env id, keys of sb3_icvf.icvf.ICVFConfig
# plus dataset (npz path, local Minari id or recipe:NAME), n_timesteps (gradient steps) and optionally
# preset (state | image). The default config of `pretrain` (shipped as sb3_icvf/zoo/configs/icvf.yml;
# -conf FILE uses another):
#
#   python -m sb3_icvf.zoo pretrain --env SweepToTop-Gripper-State-Allo-TestLayout-v0 -f logs/
#
# writes logs/icvf/SweepToTop-Gripper-State-Allo-TestLayout-v0_<run>/icvf.pt, for iql.yml's checkpoint: key.
SweepToTop-Gripper-State-Allo-TestLayout-v0:
  n_timesteps: !!float 5e4
  dataset: 'recipe:sweep/gripper-state-mixed'
  encoder: mlp
  hidden_dims: [256, 256]
  ensemble_size: 2
  gamma: 0.99
  expectile: 0.9
  tau: 0.005
  learning_rate: !!float 3e-4
  batch_size: 256
  p_curr: 0.2
  p_traj: 0.5
  p_random: 0.3
  p_samegoal: 0.5
  seed: 0
