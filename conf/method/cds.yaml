# CDS, Conservative Data Sharing (Yu et al. 2021), on CQL (appendix C.5): every batch transition is
# offered to a uniformly drawn other task under that task's Meta-World reward, and shared when its
# conservative Q-value reaches the target task's own percentile. CDS knows the reward functions;
# SRTD does not. Meta-World suites only; datasets need config_index (srtd-collect writes it).
defaults:
  - cql
  - /stage@stages.task_rewards: task_rewards   # ("next", "task_rewards"), by replaying every episode (cached)
  - _self_

name: cds
agent:
  _target_: srtd_torchrl.methods.CDS
  percentile: 50.0               # threshold: this percentile of the target task's own conservative Q-values
