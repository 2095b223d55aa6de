# scale=smoke: seconds per task, for tests; the numbers mean nothing.
name: smoke
max_episode_steps: 50
episodes: {MR: 3, RP: 2, ME: 2, MIX-EPI: 2}

datasets:
  me_expert_fraction: 0.5
  rp_mr_fraction: 0.5
  mixepi_rotation_steps: 5

sac:
  total_steps: 400
  snapshot_every: 200
  checkpoint_every: 100
  eval_episodes: 2
  expert_success: 0.9
  hyperparameters:
    learning_rate: 0.0003
    buffer_size: 1000
    batch_size: 64
    learning_starts: 100
    gamma: 0.99
    tau: 0.005
    train_freq: 1
    gradient_steps: 1

scripted:
  noise_levels: [null, 1.0, 0.1]
  episodes_per_level: 2
  eval_episodes: 2
  expert_success: 0.9
  noise_correlation: 0.0         # AR(1) coefficient of the action noise over an episode's steps (0: i.i.d.)

train:
  updates: {default: 30}
  batch_size: 32
  eval_every: 20
  eval_episodes: 1
  checkpoint_every: 10
  log_every: 5
  normalize_observations: global # one mean and std over the mix, every method (the authors' SRTD agent's; their
                                 # one-hot baselines: per_task); none | global | per_task (README, What a CPU budget shows)

embedding:                       # SRTD / TE pre-training
  epochs: 1
  batch_size: 32
  checkpoint_every: 10
  log_every: 2
  hca_steps: 10                  # SRTD+HCA: fitting steps of its two policies
