# Meta-World MT50 (zero-shot evaluation of agents trained on MT10, appendix C.2).
name: mt50
max_episode_steps: ${oc.select:scale.max_episode_steps,200}  # as mt10
reward_transform: relative    # as mt10
benchmark_seed: 0             # same configurations as mt10 for the tasks they share
configurations: mt1            # mt1: each task's own metaworld.MT1 draw | benchmark: metaworld.MT50's (the authors' code)
