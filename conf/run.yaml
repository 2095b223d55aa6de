# srtd-run: collect what the mix needs, train, evaluate (see data_collection/pipeline.py).
# Every key of train.yaml (env, dataset, method, scale, logger, seed, device, ...) is composed in
# from there, so the two commands take the same overrides; this file adds the collection's keys.
defaults:
  - train
  - _self_

behavior: sac                    # behaviour source of missing datasets: sac (paper) | scripted
collect_seed: 0                  # seed of the collection (datasets are shared across training seeds)

hydra:
  run:
    dir: outputs/run/${method.name}/${dataset.name}/seed${seed}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/run/${now:%Y-%m-%d_%H-%M-%S}
