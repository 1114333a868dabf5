# PointMaze, the cheap sibling of antmaze_cpu: the same protocol on 1M PointMaze transitions (the noisy
# waypoint PD controller walking to random goals, D4RL maze2d-style), IQL to D4RL's goal cell.
name: pointmaze_cpu
datasets: [pointmaze-medium, pointmaze-large]
seeds: [0, 1, 2]
arms: [none, icvf, oracle]
data: {transitions: 1000000, episode_steps: 1000}
pretrain: {steps: 5000}
downstream:
  transitions: 250000
  steps: 10000
  eval_interval: 2500
  eval_episodes: 50
cache_dir: results/cache/maze
workers: 2
