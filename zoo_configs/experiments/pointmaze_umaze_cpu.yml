# PointMaze, the cheap sibling of antmaze_cpu: the same protocol on 1M PointMaze-UMaze transitions (the
# noisy waypoint PD controller walking to random goals, D4RL maze2d-style), IQL to D4RL's goal cell (3, 3)
# from the start cell (1, 1). Sized on downstream seed 100 (episodes 20,000,000+): at 5k IQL steps none
# reached 0.30 and the oracle 1.00 (at 10k steps none reached 1.00 too, so 5k is where arms can differ);
# on PointMaze-Medium neither reached the goal in 10k steps (300-step paths: value must propagate further).
# About 45 min on 2 cores.
name: pointmaze_umaze_cpu
datasets: [pointmaze-umaze]
seeds: [0, 1, 2]
arms: [none, icvf, icvf_no_intent, icvf_monolithic, oracle]
data: {transitions: 1000000, episode_steps: 1000}
pretrain: {steps: 5000, per_seed: false}   # one pre-training per arm serves every downstream seed
downstream:
  transitions: 250000
  steps: 5000
  eval_interval: 1000
  eval_episodes: 50
cache_dir: results/cache/maze
workers: 2
