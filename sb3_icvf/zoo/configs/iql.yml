# IQL (offline, Box actions) in rl-baselines3-zoo's format: one section per env id. The default config of
# `--algo iql` (shipped in the package as sb3_icvf/zoo/configs/iql.yml; -conf FILE uses another):
#
#   python -m sb3_icvf.zoo train --algo iql --env SweepToTop-Gripper-State-Allo-TestLayout-v0 -n 500 -f logs/
#
# n_timesteps counts gradient steps (the env is never stepped; --eval-freq also counts gradient steps).
# Besides rl_zoo3's keys (n_timesteps, policy, policy_kwargs, env_kwargs, env_wrapper, frame_stack, ...)
# and IQL's parameters (learning_rate, batch_size, tau, gamma, expectile, temperature, max_weight,
# actor_lr_schedule), a section takes sb3-icvf's keys:
#   dataset:             npz path, local Minari id, or recipe:NAME[?param=value&...] (made on first use and
#                        cached under $SB3_ICVF_DATA; list them with `python -m sb3_icvf.zoo recipes`)
#   checkpoint:          an ICVF checkpoint (`python -m sb3_icvf.zoo pretrain ...`) for V(s)'s features
#   representation_mode: frozen (default), finetuned, or regularised (finetuned + alpha * ICVF loss)
#   alpha:               weight of the ICVF regulariser (regularised only; default 10)
#   passive_dataset:     passive data of the regulariser (regularised only; default: the dataset's frames)
# e.g. from the command line, after pre-training:
#   ... -params checkpoint:"'logs/icvf/SweepToTop-Gripper-State-Allo-TestLayout-v0_1/icvf.pt'" \
#       representation_mode:"'regularised'" alpha:10.0
SweepToTop-Gripper-State-Allo-TestLayout-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  dataset: 'recipe:sweep/gripper-state-mixed'
  learning_rate: !!float 3e-4
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  expectile: 0.7
  temperature: 3.0
  policy_kwargs: "dict(net_arch=[256, 256])"

Pendulum-v1:
  n_timesteps: !!float 2e4
  policy: 'MlpPolicy'
  dataset: 'recipe:pendulum/scripted'
  learning_rate: !!float 3e-4
  batch_size: 256
  expectile: 0.7
  temperature: 3.0
  policy_kwargs: "dict(net_arch=[256, 256])"
