# Main Table 1 row "MR 4, RP 3, ME 3" on MT10. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: mr4_rp3_me3
suite: mt10
counts: {MR: 4, RP: 3, ME: 3}
rule: ordered
seed: 0
overrides: {}
