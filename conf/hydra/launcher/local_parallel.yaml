# Parallel local sweeps: `-m hydra/launcher=local_parallel` runs jobs in joblib worker processes.
defaults:
  - joblib
n_jobs: 2          # one job per core on the 2-core reference machine
backend: loky
