# Main Table 1 row "MR 3, RP 0, ME 7" on MT10. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: mr3_me7
suite: mt10
counts: {MR: 3, ME: 7}
rule: ordered
seed: 0
overrides: {}
