# Main Table 1 row "MR 0, RP 10, ME 0" on MT10. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: rp10
suite: mt10
counts: {RP: 10}
rule: ordered
seed: 0
overrides: {}
