# scale=paper: the appendix's and the authors' code's sizes, unchanged. Needs days of CPU (or a
# cluster: hydra/launcher=slurm, one job per task).
name: paper
max_episode_steps: 200                               # authors' code
episodes: {MR: 150, RP: 100, ME: 50, MIX-EPI: 100}   # authors' code (MIX-EPI: as RP)

datasets:
  me_expert_fraction: 0.5        # ME = expert + medium-to-expert episodes (appendix A.1; split is ours)
  rp_mr_fraction: 0.5            # RP = MR and ME episodes mixed (authors' code; split is ours)
  mixepi_rotation_steps: 10      # MIX-EPI: policy changes "every few timesteps" (appendix C.3)

sac:                             # one SB3 SAC agent per task
  total_steps: 1000000           # paper: 1M SAC steps per task
  snapshot_every: 50000          # periodic behaviour-policy snapshots (plus one at first success)
  checkpoint_every: 20000        # SB3 model + replay buffer + stream chunk
  eval_episodes: 50              # every configuration once
  expert_success: 0.9            # stop when a snapshot succeeds this often (our threshold)
  hyperparameters:               # SB3 SAC defaults, but learning_starts
    learning_rate: 0.0003
    buffer_size: 1000000
    batch_size: 256
    learning_starts: 10000
    gamma: 0.99
    tau: 0.005
    train_freq: 1
    gradient_steps: 1

scripted:                        # Meta-World scripted policies + Gaussian action noise
  noise_levels: [null, 2.0, 1.0, 0.6, 0.3, 0.1]   # null: uniform random actions
  episodes_per_level: 50
  eval_episodes: 50
  expert_success: 0.9
  noise_correlation: 0.0         # AR(1) coefficient of the action noise over an episode's steps (0: i.i.d.)

train:                           # offline agents
  updates: {default: 1000000}    # Table 1: 1M iterations, every method
  batch_size: 1280               # Table 1
  eval_every: 50000
  eval_episodes: 50              # every configuration once, per task
  checkpoint_every: 10000
  log_every: 1000
  normalize_observations: global # one mean and std over the mix, every method (the authors' SRTD agent's; their
                                 # one-hot baselines: per_task); none | global | per_task (README, What a CPU budget shows)

embedding:                       # SRTD / TE pre-training
  epochs: 300  # Table 3: 300 epochs at batch 2048
  batch_size: 2048
  checkpoint_every: 5000
  log_every: 500
  hca_steps: 20000               # SRTD+HCA: fitting steps of its two policies
