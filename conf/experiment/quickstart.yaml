# @package _global_
# The README's first run: MT10 with scripted behaviour data, TD3+BC, about 3 minutes on 2 CPU
# cores. It shows the whole pipeline, not the paper's numbers (those need scale=paper).
defaults:
  - override /scale: small
  - override /dataset: me10
  - override /method: td3bc

behavior: scripted
data_root: data/quickstart
method:
  agent:
    loss:
      alpha: 0.25                # not the paper's 2.5: at 10,000 updates on relative rewards the
                                 # Q term undoes cloning (seeds 0-5 unnormalized: 33.67% here, 4.67% at
                                 # 2.5; 40.0% at today's global normalization; benchmarks/README.md)
scale:
  scripted:
    episodes_per_level: 5
    eval_episodes: 5
  train:
    updates: {default: 10000}
    eval_every: 0
    eval_episodes: 10
