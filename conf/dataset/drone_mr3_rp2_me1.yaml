# Main Table 2 row "MR 3, RP 2, ME 1" on the drone suite. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: drone_mr3_rp2_me1
suite: drone
counts: {MR: 3, RP: 2, ME: 1}
rule: ordered
seed: 0
overrides: {}
