# scale=paper: the appendix's and the authors' code's sizes, unchanged. Needs days of CPU
# or a GPU; run it on a cluster through hydra/launcher=slurm.
name: paper
episodes: {MR: 150, RP: 100, ME: 50, MIX-EPI: 100}   # authors' code (MIX-EPI: as RP)
window: {past: 4, future: 4}                        # appendix Table 3: n = 4
