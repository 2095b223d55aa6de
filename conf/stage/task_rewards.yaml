# CDS: every transition's reward under every task of the suite, by replaying its episode (cached per dataset).
_target_: srtd_torchrl.stages.TaskRewards
