# CQL(H) with one-hot task conditioning (tanh-Gaussian actor, twin critics, learned temperature):
# the fused fast step (srtd_torchrl.objectives.FusedCQLLoss, every Q-value of an update in one
# batched ensemble pass), with the reference code's conservative term. method=cql_torchrl runs
# TorchRL's CQLLoss. Variants: method.agent.loss.fixed_alpha=true, method.agent.loss.with_lagrange=true.
name: cql
conditioning: one_hot
stages: {}                       # what runs between loading the mix and the agent (conf/stage)
agent:
  _target_: srtd_torchrl.methods.FusedCQL
  hidden: [256, 256, 256]         # as TD3+BC (Table 1)
  actor_lr: 1.0e-4                # Table 1's learning rate
  critic_lr: 1.0e-4
  gamma: 0.99
  tau: 0.005
  precision: fp32                 # bf16: autocast critics on bfloat16 (CPUs with AMX or AVX512-BF16, GPUs), float32 losses
  row_blocks: true                # float32 CPU batches on numpy's one-thread BLAS in row blocks (modules/row_threads.py)
  loss:                           # swap with method.agent.loss._target_=your_module.YourLoss (a FusedCQLLoss subclass)
    _target_: srtd_torchrl.objectives.FusedCQLLoss
    _partial_: true
    loss_function: l2
    num_random: 10                # sampled actions of each kind per state (CQL paper)
    temperature: 1.0
    min_q_weight: 1.0
    fixed_alpha: false
    alpha_init: 1.0
    with_lagrange: false
    lagrange_thresh: 5.0
    deterministic_backup: true
    chunk_rows: 4096              # critic rows per call (null: one call, for a GPU); on PyTorch's kernels 1024 is faster
