# Main Table 1 row "MR 5, RP 0, ME 5" on MT10. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: mr5_me5
suite: mt10
counts: {MR: 5, ME: 5}
rule: ordered
seed: 0
overrides: {}
