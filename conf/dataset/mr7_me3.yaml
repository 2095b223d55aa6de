# Main Table 1 row "MR 7, RP 0, ME 3" on MT10. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: mr7_me3
suite: mt10
counts: {MR: 7, ME: 3}
rule: ordered
seed: 0
overrides: {}
