# PointMaze, the cheap sibling of antmaze_cpu: the same protocol on 1M PointMaze-Large transitions (the noisy
# waypoint PD controller walking to random goals, D4RL maze2d-style), IQL from the start cell (1, 1) to the goal
# cell (3, 3), 4 cells away as in antmaze_cpu. Sized on downstream seeds 100 and 101 (20 episodes from
# 20,000,000; docs/results/pointmaze_large_scout): at 10k IQL steps none reached 0.82 +- 0.17 and the oracle
# 0.88 +- 0.12 (first successes at 6k steps, the oracle's seed 100 at 10k); a goal 7 cells away, (3, 6), gave
# seed 100's none 1.00 at 12k steps and its oracle 0.05, so a farther goal does not give the oracle headroom either.
# Rates on this 2-core class with other jobs beside it: one plain 10k-step unit ~200 s, collect 1M ~110 s,
# pre-train 5k steps ~270 s; measured: 4,814 s of unit time (plain 250-380 s, regularised 860-1,220 s), so
# about 45 min on 2 cores.
name: pointmaze_cpu
datasets: [pointmaze-large]
seeds: [0, 1, 2]
arms: [none, icvf, oracle]
data: {transitions: 1000000, episode_steps: 1000}
pretrain: {steps: 5000, per_seed: false}   # one pre-training per arm serves every downstream seed
downstream:
  transitions: 250000
  steps: 10000
  eval_interval: 2000
  eval_episodes: 50
  goal_cells: {Large: [3, 3]}
cache_dir: results/cache/maze
workers: 2
