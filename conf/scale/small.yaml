# scale=small: CPU-sized (about 15 min of SAC per task on one core), same code as paper.
name: small
max_episode_steps: 200
episodes: {MR: 30, RP: 20, ME: 10, MIX-EPI: 20}

datasets:
  me_expert_fraction: 0.5
  rp_mr_fraction: 0.5
  mixepi_rotation_steps: 10

sac:
  total_steps: 60000             # ~45-65 SAC steps/s per collection here (two side by side, 2026-12-25)
  snapshot_every: 10000
  checkpoint_every: 10000
  eval_episodes: 10
  expert_success: 0.9
  hyperparameters:
    learning_rate: 0.0003
    buffer_size: 100000
    batch_size: 256
    learning_starts: 2000
    gamma: 0.99
    tau: 0.005
    train_freq: 1
    gradient_steps: 1

scripted:
  noise_levels: [null, 2.0, 1.0, 0.6, 0.3, 0.1]
  episodes_per_level: 10
  eval_episodes: 10
  expert_success: 0.9
  noise_correlation: 0.0         # AR(1) coefficient of the action noise over an episode's steps (0: i.i.d.)

train:
  updates: {default: 20000, cql: 2000, cql_torchrl: 2000}   # a CQL update costs 15-30x a TD3+BC one here: about the same wall-clock budget
  batch_size: 256
  eval_every: 10000
  eval_episodes: 10
  checkpoint_every: 2000
  log_every: 200
  normalize_observations: global # one mean and std over the mix, every method (the authors' SRTD agent's; their
                                 # one-hot baselines: per_task); none | global | per_task (README, What a CPU budget shows)

embedding:                       # SRTD / TE pre-training
  epochs: 10
  batch_size: 512
  checkpoint_every: 1000
  log_every: 100
  hca_steps: 2000                # SRTD+HCA: fitting steps of its two policies
