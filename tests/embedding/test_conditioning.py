"""The agent sees the same z in training (from dataset windows) and in evaluation (rolling window)."""

import torch

from srtd_torchrl.embedding import EmbeddingConditioning, EmbeddingLearner


def test_z_at_an_episode_start_sees_only_the_current_state():
    torch.manual_seed(0)
    learner = EmbeddingLearner(observation_dim=2, action_dim=1, n=2, sr_weight=0.0, task_hidden=(8,))
    online = EmbeddingConditioning(learner).online()
    obs = torch.randn(3, 2)
    online.reset(torch.zeros(3, dtype=torch.long), obs)
    expected = learner.task_encoder(torch.zeros(3, 2, 2), torch.zeros(3, 2, 1), torch.zeros(3, 2, 1),
                                    torch.zeros(3, 2, dtype=torch.bool), obs)
    torch.testing.assert_close(online.current(), expected)
    assert not any(p.requires_grad for p in learner.task_encoder.parameters())  # frozen for the agent
