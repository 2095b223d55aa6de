# Main Table 1 row "MR 5, RP 3, ME 2" on MT10. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: mr5_rp3_me2
suite: mt10
counts: {MR: 5, RP: 3, ME: 2}
rule: ordered
seed: 0
overrides: {}
