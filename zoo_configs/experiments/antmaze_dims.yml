# The representation-dimension ablation of the paper's appendix (d in {4, 32, 256, 2048} on
# medium-diverse; the paper's success .48 / .64 / .66 / .68). `icvf` is d = 256. Paper-sized: for a GPU.
# `python scripts/maze_probes.py --config zoo_configs/experiments/antmaze_dims.yml` probes the four.
name: antmaze_dims
datasets: [antmaze-medium-diverse]
seeds: [0, 1, 2, 3, 4]
arms: [icvf_d4, icvf_d32, icvf, icvf_d2048]
data: {transitions: 1000000, episode_steps: 1000}
pretrain: {steps: 250000, per_seed: true}
downstream: {transitions: 250000, steps: 1000000, eval_interval: 100000, eval_episodes: 50, alpha: 100.0}
cache_dir: results/cache/maze
workers: 2
