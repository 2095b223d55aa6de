# Appendix Table 5 row "MIX-EPI 10": every MT10 task has a mixed-within-episode dataset.
name: mixepi10
suite: mt10
counts: {MIX-EPI: 10}
rule: ordered
seed: 0
overrides: {}
