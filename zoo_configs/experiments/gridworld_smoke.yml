# Smoke run of the exact-ICVF gridworld check (what `sb3-icvf experiment run gridworld` runs without --config):
# the four-rooms grid at small sizes, about 30 s on one core; the full run is the config class's defaults.
steps: 1500
n_transitions: 20000
workers: 1
