# Main Table 2 row "MR 2, RP 2, ME 2" on the drone suite. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: drone_mr2_rp2_me2
suite: drone
counts: {MR: 2, RP: 2, ME: 2}
rule: ordered
seed: 0
overrides: {}
