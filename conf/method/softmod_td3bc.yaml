# Soft Modularization trained with TD3+BC (the variant in the authors' code), on the fused TD3+BC
# step (method=td3bc). On TorchRL's TD3BCLoss instead:
# method=td3bc_torchrl +body@method.agent.body=softmod method.name=softmod_td3bc_torchrl.
defaults:
  - td3bc
  - /body@agent.body: softmod
  - _self_

name: softmod_td3bc
