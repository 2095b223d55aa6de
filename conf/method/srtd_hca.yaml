# SRTD+HCA: SRTD with hindsight-credit-assignment quality instead of the episodic return (appendix C.3).
defaults:
  - srtd
  - _self_

name: srtd_hca
quality:
  estimate: hca
hca:
  hidden: [256, 256]             # Gaussian behaviour and return-conditioned policies
  steps: ${scale.embedding.hca_steps}
  batch_size: ${scale.embedding.batch_size}
  lr: 3.0e-4
