# Soft Modularization (Yang et al. 2020) trained with CQL (appendix B.3); one-hot task embedding
# drives the routing. On the fused CQL step (method=cql): the twin soft-modular critics are one
# vmapped BodyEnsemble. On TorchRL's CQLLoss instead:
# method=cql_torchrl +body@method.agent.body=softmod method.name=softmod_torchrl.
# The authors' code trains it with TD3+BC: method=softmod_td3bc.
defaults:
  - cql
  - /body@agent.body: softmod
  - _self_

name: softmod
agent:
  loss:
    chunk_rows: 1024             # its critics run on PyTorch's kernels (row blocks take plain MLPs only)
