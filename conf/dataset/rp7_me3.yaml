# Main Table 1 row "MR 0, RP 7, ME 3" on MT10. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: rp7_me3
suite: mt10
counts: {RP: 7, ME: 3}
rule: ordered
seed: 0
overrides: {}
