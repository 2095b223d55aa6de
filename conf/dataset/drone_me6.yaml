# Main Table 2 row "MR 0, RP 0, ME 6" on the drone suite. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: drone_me6
suite: drone
counts: {ME: 6}
rule: ordered
seed: 0
overrides: {}
