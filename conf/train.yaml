# srtd-train: one offline agent on one dataset mix, evaluated on the mix's suite.
defaults:
  - env: mt10
  - dataset: mr5_rp3_me2
  - method: td3bc
  - scale: small
  - logger: csv
  - _self_

seed: 0                          # seeds networks, sampling and evaluation
threads: auto                    # CPU threads: auto (OMP_NUM_THREADS if set, else the usable cores / the launcher's jobs
                                 # at once) or a count; see srtd_torchrl/threads.py
device: cpu                      # the networks' device: cpu, cuda, cuda:<index> or auto (data and envs stay on the CPU)
data_root: data                  # the dataset store (see srtd-collect)
stage_cache: null                # a folder: runs share finished stages (an embedding trained on the same data with the
                                 # same settings and seed is copied, not trained again; srtd_torchrl/stages/cache.py)
zero_shot: null                  # e.g. mt50: also evaluate on that suite (embedding methods; appendix Table 4)
flush_denormal: false            # true: flush subnormal floats to zero (CPU FTZ/DAZ, as XLA does), set before the first
                                 # parallel op so every OpenMP thread has it; see README Benchmarks (saturated CQL policies).
                                 # Threads keep the setting they started with: a warning says when a sweep mixes the two
matmul_precision: highest        # float32 products: highest (IEEE), high (TF32 on GPUs), medium (also bfloat16 products
                                 # with float32 accumulation on CPUs with AMX or AVX512-BF16, and GPUs; a warning where
                                 # the device lacks them); weights and other ops stay float32

hydra:
  run:
    dir: outputs/train/${method.name}/${dataset.name}/seed${seed}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/train/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}   # one folder per override set: a rerun resumes each job
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [data_root, logger, hydra/launcher]
