adam_eps: 0.0003125
augmentation:
  brightness: 0.1
  contrast: 0.1
  pad: 8
  pad_mode: replicate
batch_size: 32
encoder: nature
encoder_kwargs: {}
ensemble_size: 2
expectile: 0.9
final_activation: true
gamma: 0.99
goal_mode: atari
hidden_dims:
- 256
- 256
intent_sametraj: false
learning_rate: 0.0001
min_q: true
mixed_precision: 'no'
p_curr: 0.2
p_random: 0.3
p_samegoal: 0.5
p_traj: 0.5
seed: 0
tau: 0.005
variant: multilinear
