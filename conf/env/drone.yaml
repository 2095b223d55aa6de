# The drone-navigation suite on the embedded MuJoCo simulator (appendix A.2; main Table 2).
name: drone
max_episode_steps: ${oc.select:scale.max_episode_steps,200}  # 0.5 s steps: 100 s flights at 200
reward_transform: raw         # appendix eq. (1) is the training reward as is
benchmark_seed: 0             # seed of each task's 50 start/goal configurations
