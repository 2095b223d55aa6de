# srtd-run: collect what the mix needs, train, evaluate (see srtd_torchrl/run.py).
defaults:
  - env: mt10
  - dataset: mr5_rp3_me2
  - method: td3bc
  - scale: small
  - logger: csv
  - _self_

behavior: sac                    # behaviour source of missing datasets: sac (paper) | scripted
collect_seed: 0                  # seed of the collection (datasets are shared across training seeds)
seed: 0                          # seed of training and evaluation
data_root: data
zero_shot: null                  # as in train.yaml
flush_denormal: false            # as in train.yaml

hydra:
  run:
    dir: outputs/run/${method.name}/${dataset.name}/seed${seed}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/run/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}   # one folder per override set: a rerun resumes each job
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [data_root, logger, hydra/launcher]
