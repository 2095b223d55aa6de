# SRTD+HCA: SRTD with hindsight-credit-assignment quality instead of the episodic return (appendix C.3).
defaults:
  - srtd
  - override /stage@stages.quality: hindsight_quality
  - _self_

name: srtd_hca
