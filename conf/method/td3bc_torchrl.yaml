# TD3+BC on torchrl.objectives.TD3BCLoss: the reference the fused default (method=td3bc) is checked
# against, and the base of pcgrad_torchrl and of custom TD3BCLoss subclasses (+body@method.agent.body=softmod:
# Soft-Mod on TorchRL's loss).
name: td3bc_torchrl
conditioning: one_hot            # task_context = one_hot(task_id)
stages: {}                       # what runs between loading the mix and the agent (conf/stage)
agent:
  _target_: srtd_torchrl.methods.TD3BC
  hidden: [256, 256, 256]         # Table 1: 3 layers of 256, ReLU, He init
  lr: 1.0e-4                      # Table 1
  gamma: 0.99                     # Table 1
  policy_delay: 2                 # Table 1
  tau: 0.005                      # Table 1 (Polyak)
  loss:                           # swap with method.agent.loss._target_=your_module.YourLoss
    _target_: torchrl.objectives.TD3BCLoss
    _partial_: true
    bounds: [-1.0, 1.0]
    alpha: 2.5                    # Table 1: behaviour regularizer
    policy_noise: 0.2             # Table 1
    noise_clip: 0.5               # Table 1
    loss_function: l2             # TD3_BC's MSE critic loss
