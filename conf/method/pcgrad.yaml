# PCGrad (Yu et al. 2020) over per-task TD3+BC losses (appendix B.2): 6x160 networks, else Table 1.
defaults:
  - td3bc_torchrl
  - _self_

name: pcgrad
_target_: srtd_torchrl.methods.PCGradTD3BC
hidden: [160, 160, 160, 160, 160, 160]   # appendix B.2
gradient_mode: split             # each task's gradient from its own rows | batched / loop: whole-batch backward per task
seed: ${seed}                    # order of the projections
loss:
  _target_: srtd_torchrl.objectives.PerSampleTD3BCLoss  # TD3BCLoss with each sample's own BC term
  reduction: none                # per-sample losses, averaged per task by PCGrad
