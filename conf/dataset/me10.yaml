# Main Table 1 row "MR 0, RP 0, ME 10" on MT10. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: me10
suite: mt10
counts: {ME: 10}
rule: ordered
seed: 0
overrides: {}
