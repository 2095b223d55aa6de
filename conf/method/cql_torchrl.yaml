# CQL on torchrl.objectives.CQLLoss (tanh-Gaussian actor): the loop the fused default (method=cql)
# is measured against (+body@method.agent.body=softmod: Soft-Mod on TorchRL's loss).
# Variants: method.agent.loss.fixed_alpha=true (fixed temperature), method.agent.loss.with_lagrange=true,
# method.agent.loss.max_q_backup=true. TorchRL's conservative term differs from the CQL reference code:
# see srtd_torchrl/objectives/fused_cql.py.
name: cql_torchrl
conditioning: one_hot
stages: {}                       # what runs between loading the mix and the agent (conf/stage)
agent:
  _target_: srtd_torchrl.methods.CQL
  hidden: [256, 256, 256]         # as TD3+BC (Table 1)
  actor_lr: 1.0e-4                # Table 1's learning rate
  critic_lr: 1.0e-4
  gamma: 0.99
  tau: 0.005
  loss:
    _target_: torchrl.objectives.CQLLoss
    _partial_: true
    loss_function: l2
    num_random: 10                # sampled actions for the CQL term (CQL paper)
    temperature: 1.0
    min_q_weight: 1.0
    fixed_alpha: false
    alpha_init: 1.0
    with_lagrange: false
    lagrange_thresh: 5.0
    deterministic_backup: true
    max_q_backup: false
