# AntMaze-medium-diverse and -large-diverse on 2 CPU cores, sized to about 2.5 hours from rates measured
# on one core (ant collection ~1,500 steps/s, ICVF state pre-training ~24 steps/s, IQL ~50 steps/s plain
# and ~15 with the ICVF regulariser, one 50-episode AntMaze evaluation ~90 s):
#   collect 2 x 1M transitions      ~ 1,400 core-s
#   pre-train 2 x 10k steps         ~   830 core-s (one pre-training per dataset serves the 3 seeds)
#   IQL 18 units x 15k steps        ~ 9,000 core-s (6 regularised, 12 plain)
#   evaluations 18 x 3 x 50 eps     ~ 4,900 core-s
# The paper ran 250k pre-training and 1M IQL steps (antmaze_paper.yml); 15k steps is where a CPU run stops,
# and the learning curves show where it stands then.
name: antmaze_cpu
datasets: [antmaze-medium-diverse, antmaze-large-diverse]
seeds: [0, 1, 2]
arms: [none, icvf, oracle]
data: {transitions: 1000000, episode_steps: 1000}
pretrain: {steps: 10000, per_seed: false}
downstream:
  transitions: 250000
  steps: 15000
  eval_interval: 5000
  eval_episodes: 50
  mode: regularised
  placement: v_only
  alpha: 100.0
cache_dir: results/cache/maze
workers: 2
