# Main Table 2 row "MR 6, RP 0, ME 0" on the drone suite. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: drone_mr6
suite: drone
counts: {MR: 6}
rule: ordered
seed: 0
overrides: {}
