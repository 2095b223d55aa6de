# srtd-collect: behaviour data for the tasks of a suite (see data_collection/collect.py).
defaults:
  - env: mt10
  - scale: smoke
  - _self_

behavior: sac                        # sac (the paper's path) | scripted (Meta-World's scripted policies + noise)
tasks: null                          # null: every task of the suite; a list, e.g. [reach-v3, push-v3]; or one name
qualities: [MR, ME, RP, MIX-EPI]     # datasets written per task
seed: 0                              # seeds the agent, the env configurations and every draw
data_root: data                      # the dataset store (relative paths: from where you run)
threads: auto                        # CPU threads (SAC's networks): auto (this process's share of the cores) or a count

hydra:
  job:
    chdir: false
