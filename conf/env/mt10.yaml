# Meta-World MT10 (the paper's training suite).
name: mt10
max_episode_steps: ${oc.select:scale.max_episode_steps,200}  # 200: authors' code (Meta-World: 500); smoke scale shortens it
reward_transform: relative    # paper appendix A.1: reward / 10, then r_t - r_{t-1}
benchmark_seed: 0             # seed of each task's 50 object/goal configurations
configurations: mt1            # mt1: each task's own metaworld.MT1 draw | benchmark: metaworld.MT10's (the authors' code)
