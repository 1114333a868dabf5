# The dimension ablation's success rates on 2 CPU cores: d = 4 and 32 beside `icvf` (d = 256) on
# AntMaze-medium-diverse, with antmaze_cpu.yml's settings (10k pre-training steps, goal cell (3, 3), 30k IQL
# steps, regularised in V(s), alpha 100). The downstream settings equal antmaze_cpu's, so the three `icvf`
# units of that run are these units: copy results/antmaze_cpu/runs/antmaze-medium-diverse-icvf-s*.json into
# results/antmaze_dims_cpu/runs and they are reused, not retrained. The d = 4 and d = 32 checkpoints are
# those of the probe run (docs/results/antmaze_dims_probes).
# Each regularised unit takes ~45 min on a core, so 6 new units are ~4.5 core-hours; one seed of each
# (--set "seeds=[0]") is ~1.5 core-hours. A later subset runs against the same checkpoints with
# --set "seeds=[1]" --set pretrain.seed=0. d = 2048 is for a GPU
# (antmaze_dims.yml): its pre-training runs at 0.6 steps/s on a core.
name: antmaze_dims_cpu
datasets: [antmaze-medium-diverse]
seeds: [0, 1, 2]
arms: [icvf_d4, icvf_d32, icvf]
data: {transitions: 1000000, episode_steps: 1000}
pretrain: {steps: 10000, per_seed: false}
downstream:
  transitions: 250000
  steps: 30000
  eval_interval: 10000
  eval_episodes: 50
  goal_cells: {Medium: [3, 3], Large: [3, 3]}
  mode: regularised
  placement: v_only
  alpha: 100.0
cache_dir: results/cache/maze
workers: 1
