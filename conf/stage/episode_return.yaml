# R(s, a) in L_SR: the discounted return of the transition's episode (the authors' code).
_target_: srtd_torchrl.stages.EpisodeReturnQuality
gamma: 0.99                      # authors' code
normalize: false                 # true: divide by the largest |R| of each dataset
