# PCGrad over per-task TD3+BC losses on torchrl.objectives.TD3BCLoss: the reference method=pcgrad is timed against.
defaults:
  - td3bc_torchrl
  - _self_

name: pcgrad_torchrl
agent:
  _target_: srtd_torchrl.methods.PCGradTD3BC
  hidden: [160, 160, 160, 160, 160, 160]   # appendix B.2
  gradient_mode: split           # each task's gradient from its own rows | batched / loop: whole-batch backward per task
  seed: ${seed}                  # order of the projections
  loss:
    _target_: srtd_torchrl.objectives.PerSampleTD3BCLoss  # TD3BCLoss with each sample's own BC term
    reduction: none              # per-sample losses, averaged per task by PCGrad
