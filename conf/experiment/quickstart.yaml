# @package _global_
# The README's first run: MT10 with scripted behaviour data, TD3+BC, about 4 minutes on 2 CPU
# cores. It shows the whole pipeline, not the paper's numbers (those need scale=paper).
defaults:
  - override /scale: small
  - override /dataset: me10

behavior: scripted
data_root: data/quickstart
scale:
  scripted:
    episodes_per_level: 5
    eval_episodes: 5
  train:
    updates: {default: 10000}
    eval_every: 0
    eval_episodes: 10
