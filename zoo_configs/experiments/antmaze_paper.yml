# The paper's protocol (Table 3): 250k pre-training steps, 1M IQL steps on 250k labelled transitions,
# 5 seeds, every arm, all four datasets. For a GPU or a long run (days on CPU).
name: antmaze_paper
datasets: [antmaze-medium-diverse, antmaze-medium-play, antmaze-large-diverse, antmaze-large-play]
seeds: [0, 1, 2, 3, 4]
arms: [none, icvf, icvf_no_intent, icvf_monolithic, oracle, vip, cpc, curl, apv, rlv]
data: {transitions: 1000000, episode_steps: 1000}
pretrain: {steps: 250000, per_seed: true}
downstream:
  transitions: 250000
  steps: 1000000
  eval_interval: 100000
  eval_episodes: 50
  mode: regularised
  placement: v_only
  alpha: 100.0
  iql: {expectile: 0.9, temperature: 10.0}
cache_dir: results/cache/maze
workers: 2
