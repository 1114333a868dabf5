# Smoke run of the offline learners' sanity check (what `sb3-icvf experiment run offline_sanity` runs without
# --config): CartPole CQL QR-DQN, Pendulum IQL and CQLSAC at tiny sizes, a plumbing check (seconds).
name: offline_sanity
tasks:
- cartpole
- pendulum
- pendulum_cqlsac
sanity:
  cartpole_transitions: 3000
  cartpole_epsilon: 0.4
  cartpole_steps: 300
  pendulum_transitions: 2000
  pendulum_noise: 2.5
  pendulum_steps: 200
  eval_episodes: 2
  seed: 0
  tasks:
  - cartpole
  - pendulum
cqlsac:
  transitions: 2000
  noise: 2.5
  steps: 40
  net_arch:
  - 32
  - 32
  batch_size: 64
  cql_alpha: 5.0
  cql_n_actions: 4
  actor_learning_rate: null
  eval_every: 20
  eval_episodes: 1
  seed: 0
