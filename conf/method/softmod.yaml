# Soft Modularization (Yang et al. 2020) trained with CQL (appendix B.3); one-hot task embedding
# drives the routing. The authors' code trains it with TD3+BC instead: method=softmod_td3bc.
defaults:
  - cql_torchrl
  - /body@body: softmod
  - _self_

name: softmod
