# Main Table 1 row "MR 0, RP 5, ME 5" on MT10. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: rp5_me5
suite: mt10
counts: {RP: 5, ME: 5}
rule: ordered
seed: 0
overrides: {}
