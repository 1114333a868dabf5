# AntMaze-medium-diverse and -large-diverse on 2 CPU cores, with the goal 4 cells from the start.
# D4RL's goal (Medium (6, 6), Large (7, 9)) is about 400 ant steps away, and IQL does not reach it within
# CPU step counts: the oracle scored 0.0 at 25k-100k steps (docs/results/antmaze_oracle_steps). At the goal
# cell (3, 3), 4 cells away in both mazes, the oracle reached 0.35 and `none` 0.20 at 30k steps (one seed,
# docs/results/antmaze_oracle_diagnostics), so 30k IQL steps is where this comparison can show something.
# Rates measured on one core of this 2-core class: IQL ~50 steps/s alone, ~30 with a second job beside it;
# one 50-episode evaluation ~90 s; ant collection ~1,500 steps/s; ICVF state pre-training ~24 steps/s.
#   collect 2 x 1M transitions                 ~  2,000 core-s (medium-diverse is cached after its first run)
#   pre-train 2 x 10k steps                    ~    840 core-s (one pre-training per dataset serves 3 seeds)
#   IQL 12 plain units x 30k steps + 3 evals   ~ 12,000 core-s
#   IQL 6 regularised units (alpha 100)        ~ 14,000 core-s
# That is about 4 h on 2 cores, over the 2.5 h aim: the step count cannot shrink without losing the
# headroom above (at 20k steps the oracle scored 0.05). One dataset (--set datasets=[...]) is ~2 h.
# Measured: the medium-diverse half took 7,507 s (docs/results/antmaze_cpu). On large-diverse, 30k steps is too few:
# a scout on seed 100 gave the oracle 0.05 and none 0.00 at 30k, and 0.25 and 0.15 at 50k
# (docs/results/antmaze_large_scout), so IQL runs 50k steps there (downstream.maze_steps), about 1.7x the
# medium half's unit time. One dataset at a time: --set "datasets=[antmaze-large-diverse]"; a unit keeps the
# same cache key whether its steps came from steps or maze_steps. Measured: the large half's seeds 0-1 took
# 7,571 s on 2 cores (a regularised unit ~4,900 s, a plain one ~1,300 s); seed 2 took 5,686 s more (with other
# jobs beside it), so the large half's 3 seeds took ~3.7 h.
name: antmaze_cpu
datasets: [antmaze-medium-diverse, antmaze-large-diverse]
seeds: [0, 1, 2]
arms: [none, icvf, oracle]
data: {transitions: 1000000, episode_steps: 1000}
pretrain: {steps: 10000, per_seed: false}
downstream:
  transitions: 250000
  steps: 30000
  eval_interval: 10000
  eval_episodes: 50
  goal_cells: {Medium: [3, 3], Large: [3, 3]}
  maze_steps: {Large: 50000}
  mode: regularised
  placement: v_only
  alpha: 100.0
cache_dir: results/cache/maze
workers: 2
