"""Shared test helpers: tiny synthetic episodes and datasets in the real format."""

from __future__ import annotations

import srtd_torchrl  # noqa: F401  (first: the test process waits passively too, as every command does)

# isort: split
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from tqdm import tqdm

from srtd_torchrl.data import BehaviorPolicy, DatasetMetadata, DatasetStore
from srtd_torchrl.envs import get_suite
from srtd_torchrl.envs.metaworld_configurations import CACHE_VARIABLE

OBS_DIM, ACT_DIM = 39, 4


@pytest.fixture(scope="session", autouse=True)
def configurations_kept_in_the_session_folder(tmp_path_factory):
    """Meta-World configurations are kept in this session's folder (commands started by tests inherit it), not ~/.cache."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(CACHE_VARIABLE, str(tmp_path_factory.mktemp("cache")))
        yield


def open_bars() -> list[tqdm]:
    """The progress bars that are still open (a closed bar leaves tqdm's register of instances)."""
    return list(tqdm._instances)


def synthetic_episode(length: int, *, seed: int, obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM,
                      behavior_id: int = 0) -> TensorDict:
    """A ``[length]`` episode with consistent next observations, truncated at its end."""
    gen = torch.Generator().manual_seed(seed)
    states = torch.randn(length + 1, obs_dim, generator=gen)
    truncated = torch.zeros(length, 1, dtype=torch.bool)
    truncated[-1] = True
    return TensorDict(
        {
            "observation": states[:-1],
            "action": torch.rand(length, act_dim, generator=gen) * 2 - 1,
            "behavior_id": torch.full((length,), behavior_id, dtype=torch.int64),
            "next": {
                "observation": states[1:],
                "reward": torch.rand(length, 1, generator=gen),
                "env_reward": torch.rand(length, 1, generator=gen) * 10,
                "terminated": torch.zeros(length, 1, dtype=torch.bool),
                "truncated": truncated,
                "success": torch.rand(length, 1, generator=gen) > 0.8,
            },
        },
        batch_size=[length],
    )


def metadata_for(task: str, quality: str, *, suite: str = "mt10", max_episode_steps: int = 20,
                 obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM, seed: int = 0,
                 reward_transform: str = "relative") -> DatasetMetadata:
    return DatasetMetadata(
        suite=suite, task=task, task_id=get_suite(suite).task_id(task), quality=quality,
        observation_dim=obs_dim, action_dim=act_dim, max_episode_steps=max_episode_steps,
        reward_transform=reward_transform, behavior_source="synthetic", seed=seed,
        behavior_policies=(BehaviorPolicy(id=0, name="random", success_rate=0.0),
                           BehaviorPolicy(id=1, name="better", success_rate=0.5)),
    )


def write_synthetic(store: DatasetStore, task: str, quality: str, *, episodes: int = 3,
                    lengths: tuple[int, ...] = (7, 5, 9), seed: int = 0, overwrite: bool = False,
                    obs_dim: int = OBS_DIM, **meta_kwargs):
    eps = [synthetic_episode(lengths[i % len(lengths)], seed=seed * 100 + i, behavior_id=i % 2, obs_dim=obs_dim)
           for i in range(episodes)]
    meta = metadata_for(task, quality, seed=seed, obs_dim=obs_dim, **meta_kwargs)
    return store.write(eps, meta, overwrite=overwrite)


@pytest.fixture
def store(tmp_path: Path) -> DatasetStore:
    return DatasetStore(tmp_path / "data")


@pytest.fixture
def written(store: DatasetStore):
    """One small valid dataset (reach-v3, MR) in a fresh store."""
    return write_synthetic(store, "reach-v3", "MR")
