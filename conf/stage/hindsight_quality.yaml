# R(s, a) in L_SR: SRTD+HCA's hindsight advantage (appendix C.3), fitted once per run (<run>/quality/hca_quality.pt).
_target_: srtd_torchrl.stages.HindsightQuality
gamma: 0.99                      # discount of the return-to-go
normalize: false                 # true: divide by the largest |R| of each dataset
hidden: [256, 256]               # Gaussian behaviour and return-conditioned policies
steps: ${scale.embedding.hca_steps}
batch_size: ${scale.embedding.batch_size}
lr: 3.0e-4
