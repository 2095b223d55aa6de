# SRTD+ID's imaginary demonstrations from the skill and task decoders (appendix B.4).
_target_: srtd_torchrl.stages.ImaginaryDemonstrations
mode: paper                      # paper: one step from amount * N real transitions | authors: rollouts, noisy skill latent
amount: 0.5                      # appendix B.4: "half size to the offline dataset"
noise_std: 0.1                   # authors mode: std of the noise on the skill decoder's latent
rollout_steps: 4                 # authors mode: imagined steps from every real transition but episode ends
