# TD3+BC with one-hot task conditioning (appendix B.1, Table 1): the fused fast step
# (srtd_torchrl.objectives.FusedTD3BCLoss, twin critics as one ensemble network).
# method=td3bc_torchrl runs the same math on torchrl.objectives.TD3BCLoss.
name: td3bc
conditioning: one_hot            # task_context = one_hot(task_id)
elite_fraction: 0.2              # steered conditionings only: the top 20% episodes (by return) give the online context
stages: {}                       # what runs between loading the mix and the agent (conf/stage)
agent:
  _target_: srtd_torchrl.methods.FusedTD3BC
  hidden: [256, 256, 256]         # Table 1: 3 layers of 256, ReLU, He init
  lr: 1.0e-4                      # Table 1
  gamma: 0.99                     # Table 1
  policy_delay: 2                 # Table 1
  tau: 0.005                      # Table 1 (Polyak)
  precision: fp32                 # bf16: autocast networks on bfloat16 (CPUs with AMX or AVX512-BF16, GPUs), float32 losses
  compile: false                  # true: torch.compile the losses (tens of seconds to compile)
  row_blocks: true                # float32 CPU batches on numpy's one-thread BLAS in row blocks (modules/row_threads.py)
  hand_gradients: true            # with row_blocks: both steps' gradients by hand in the blocks (objectives/td3bc_row_blocks.py)
  loss:                           # swap with method.agent.loss._target_=your_module.YourLoss (a FusedTD3BCLoss subclass)
    _target_: srtd_torchrl.objectives.FusedTD3BCLoss
    _partial_: true
    bounds: [-1.0, 1.0]
    alpha: 2.5                    # Table 1: behaviour regularizer
    policy_noise: 0.2             # Table 1
    noise_clip: 0.5               # Table 1
