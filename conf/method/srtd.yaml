# SRTD (the paper's method): skill-regularized task embeddings, then TD3+BC on observation ++ z.
# Stages: the quality R(s, a) that weights L_SR, then the embedding pre-training (conf/stage).
defaults:
  - td3bc                        # the agent: TD3+BC, appendix Table 1
  - /stage@stages.quality: episode_return
  - /stage@stages.embedding: embedding
  - _self_

name: srtd
conditioning: embedding          # task_context = z = q_theta(tau) of the agent's own last n steps
