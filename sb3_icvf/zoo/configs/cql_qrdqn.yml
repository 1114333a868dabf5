# CQL on QR-DQN (offline, Discrete actions) in rl-baselines3-zoo's format: one section per env id. The default
# config of `--algo cql_qrdqn` (shipped as sb3_icvf/zoo/configs/cql_qrdqn.yml; -conf FILE uses another):
#
#   python -m sb3_icvf.zoo train --algo cql_qrdqn --env CartPole-v1 -f logs/
#
# n_timesteps counts gradient steps. Besides rl_zoo3's keys and CQLQRDQN's / QRDQN's parameters
# (cql_alpha, eval_epsilon, learning_rate, batch_size, tau, gamma, target_update_interval, max_grad_norm,
# ...), a section takes sb3-icvf's keys: dataset (npz path, local Minari id or recipe:NAME), checkpoint,
# representation_mode (frozen | finetuned | regularised), alpha and passive_dataset (see iql.yml).
CartPole-v1:
  n_timesteps: !!float 2e4
  policy: 'MlpPolicy'
  dataset: 'recipe:cartpole/scripted'
  learning_rate: !!float 1e-3
  batch_size: 256
  target_update_interval: 500
  cql_alpha: 4.0
  policy_kwargs: "dict(n_quantiles=50, net_arch=[256, 256])"
