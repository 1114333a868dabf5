# A few minutes on 2 cores: every stage of the AntMaze protocol on tiny sizes (a test runs it).
name: antmaze_smoke
datasets: [antmaze-umaze-diverse]
seeds: [0]
arms: [none, icvf, oracle]
data: {transitions: 3000, episode_steps: 500}
pretrain: {steps: 60}
downstream:
  transitions: 1500
  steps: 40
  eval_interval: 20
  eval_episodes: 2
  goal_cells: {UMaze: [1, 3]}   # next to the start, so a short evaluation can reach it
cache_dir: results/cache/maze_smoke
workers: 1
