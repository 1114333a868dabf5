# A tiny end-to-end run of the Atari experiment for the tests (about a minute on one core): one game, one
# seed, every mode of the ICVF arm, the oracle; short videos, a few hundred transitions, a few steps.
name: atari_smoke
games: [Pong]
seeds: [0]
arms: [none, icvf, icvf_frozen, oracle, bc, random_frozen]
videos: {videos: 1, frames: 240, size: [160, 120], epsilon: 0.1, seed: 1000}
labelled: {transitions: 300, epsilon: 0.3, oracle_transitions: 200}
pretrain:
  steps: 3
  shared: {hidden_dims: [16], batch_size: 8, encoder_kwargs: {features_dim: 32}}
  icvf: {ensemble_size: 1}
downstream:
  steps: 4
  eval_interval: 2
  eval_episodes: 2
  max_episode_steps: 30
  n_quantiles: 5
  cql: {batch_size: 8, target_update_interval: 2}
probe: {frames: 120, test_fraction: 0.3}
cache_dir: results/cache/atari_smoke
workers: 1
