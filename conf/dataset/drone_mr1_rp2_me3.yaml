# Main Table 2 row "MR 1, RP 2, ME 3" on the drone suite. Task-to-quality rule: see srtd_torchrl/data/mix.py.
name: drone_mr1_rp2_me3
suite: drone
counts: {MR: 1, RP: 2, ME: 3}
rule: ordered
seed: 0
overrides: {}
