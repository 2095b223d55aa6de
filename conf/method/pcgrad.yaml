# PCGrad (Yu et al. 2020) over per-task TD3+BC losses (appendix B.2) on the fused TD3+BC step:
# 6x160 networks, else Table 1. method=pcgrad_torchrl runs it on torchrl.objectives.TD3BCLoss.
defaults:
  - td3bc
  - _self_

name: pcgrad
agent:
  _target_: srtd_torchrl.methods.FusedPCGradTD3BC
  hidden: [160, 160, 160, 160, 160, 160]   # appendix B.2
  gradient_mode: split           # each task's gradient from its own rows | batched / loop: whole-batch backward per task
  seed: ${seed}                  # order of the projections
  loss:
    reduction: none              # per-sample losses (each with its own BC term), averaged per task by PCGrad
