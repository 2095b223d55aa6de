# Main Table 2 row "MR 0, RP 6, ME 0" on the drone suite. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: drone_rp6
suite: drone
counts: {RP: 6}
rule: ordered
seed: 0
overrides: {}
