# Main Table 1 row "MR 10, RP 0, ME 0" on MT10. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: mr10
suite: mt10
counts: {MR: 10}
rule: ordered
seed: 0
overrides: {}
