"""The agent sees the same z in training (from dataset windows) and in evaluation (rolling window)."""

import numpy as np
import torch

from data_collection.episodes import record_episode
from srtd_torchrl.data import episodes_to_tensordict
from srtd_torchrl.embedding import EmbeddingConditioning, EmbeddingLearner
from srtd_torchrl.envs import get_suite
from srtd_torchrl.modules import TASK_CONTEXT


def test_dataset_and_rolling_window_give_the_same_z_on_the_same_trajectory():
    env = get_suite("mt10").make_env("push-v3", max_episode_steps=12)
    rng = np.random.default_rng(0)
    episodes = [record_episode(env, lambda o: rng.uniform(-1, 1, 4), behavior_id=0, seed=s) for s in (0, 1)]
    data = episodes_to_tensordict(episodes, task_id=1)
    torch.manual_seed(0)
    conditioning = EmbeddingConditioning(EmbeddingLearner(observation_dim=39, action_dim=4, n=3, sr_weight=0.0,
                                                          task_hidden=(16,)))
    conditioning.annotate(data)
    for e, episode in enumerate(episodes):
        rows = data["episode"] == e
        online = conditioning.online()
        online.reset(torch.tensor([1]), episode["observation"][:1])
        for t in range(episode.batch_size[0]):
            torch.testing.assert_close(online.current()[0], data[TASK_CONTEXT][rows][t])
            online.observe(episode["action"][t:t + 1], episode["next", "reward"][t:t + 1],
                           episode["next", "observation"][t:t + 1])
            torch.testing.assert_close(online.current()[0], data["next", TASK_CONTEXT][rows][t])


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
