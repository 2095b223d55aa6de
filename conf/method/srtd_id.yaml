# SRTD+ID: SRTD plus imaginary demonstrations from the skill and task decoders (appendix B.4).
defaults:
  - srtd
  - /stage@stages.imaginary: imaginary
  - _self_

name: srtd_id
