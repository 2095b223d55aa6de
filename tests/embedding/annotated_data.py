"""Tiny task-embedding-annotated data and the untrained learner that annotated it."""

import torch

from srtd_torchrl.data import episodes_to_tensordict
from srtd_torchrl.embedding import EmbeddingConditioning, EmbeddingLearner
from tests.conftest import synthetic_episode


def annotated_data(*, task_ids: tuple[int, ...], length: int, episodes: int = 3):
    """``episodes`` synthetic episodes of ``length`` steps per task, numbered across tasks."""
    data = torch.cat([episodes_to_tensordict([synthetic_episode(length, seed=s) for s in range(episodes)],
                                             task_id=task) for task in task_ids])
    data.set("episode", torch.arange(episodes * len(task_ids)).repeat_interleave(length))
    torch.manual_seed(0)
    learner = EmbeddingLearner(observation_dim=39, action_dim=4, n=2, skill_hidden=(16,), task_hidden=(16,))
    EmbeddingConditioning(learner).annotate(data)
    return data, learner
