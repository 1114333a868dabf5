# The paper's Atari setting (its Figure 4 and appendix "Atari") for a GPU or a long run: four games, every
# arm, 100k labelled transitions. The paper pre-trained on about 90 minutes of YouTube video per game: set
# videos.video_dir (and videos.manifest, e.g. zoo_configs/atari_youtube_videos.yaml) to a folder of those
# files to use them (the oracle arm then has no labels: drop it); by default 8 corrupted videos of 40k
# frames per game are made here (160k frames after frame skip 2). With a DQN-Replay download, set
# labelled.replay_dir (e.g. dqn_replay/{game}/1/replay_logs) to subsample its checkpoints as the paper did.
# Pre-training and CQL step counts are our choice (the paper does not state them).
name: atari_paper
games: [Pong, Breakout, Seaquest, Qbert]
seeds: [0, 1, 2, 3, 4]
arms: [none, icvf, icvf_frozen, icvf_finetuned, oracle, vip, cpc, curl, apv, rlv]
videos: {videos: 8, frames: 40000, size: [640, 480], epsilon: 0.1, seed: 1000}
labelled: {transitions: 100000, epsilon: 0.3, seed: 0}
pretrain:
  steps: 250000
  shared: {batch_size: 64}
downstream:
  steps: 500000
  eval_interval: 50000
  eval_episodes: 10
  max_episode_steps: 27000
  mode: regularised
  alpha: 10.0
  n_quantiles: 200
  cql: {batch_size: 32, learning_rate: 5.0e-5, target_update_interval: 2000, cql_alpha: 4.0}
probe: {frames: 20000, test_fraction: 0.3}
cache_dir: results/cache/atari
workers: 1
