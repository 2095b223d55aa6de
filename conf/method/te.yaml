# TE: task embeddings without skill regularization (the paper's ablation; main-paper bar charts).
defaults:
  - srtd
  - _self_

name: te
stages:
  embedding:
    sr_weight: 0.0               # no skill networks, no L_SR
