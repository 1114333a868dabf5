# The exact-ICVF gridworld check at full size (`make gridworld`; docs/results/gridworld was made with these
# values): 200k passive transitions on the four-rooms grid, d = 16.
steps: 40000
n_transitions: 200000
noise: 0.3
gamma: 0.95
hidden_dims:
- 64
- 16
batch_size: 256
learning_rate: 0.002
tau: 0.05
expectile: 0.9
final_activation: false
n_probe_goals: 20
seed: 0
workers: 2
plot: true
random_walk: true
