"""A tiny MT10 store of synthetic datasets, and the real `train` config shrunk to fit it."""

from __future__ import annotations

import numpy as np
from hydra import compose, initialize_config_module

from data_collection.episodes import record_episode
from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.data import DatasetStore
from srtd_torchrl.data.named_mixes import named_mix
from srtd_torchrl.envs import get_suite
from tests.conftest import metadata_for, write_synthetic

SMALL_NETS = ["method.agent.hidden=[32,32]", "scale.train.eval_episodes=1", "env.max_episode_steps=10"]


def synthetic_mt10_store(root, mix="mr5_rp3_me2") -> DatasetStore:
    store = DatasetStore(root)
    for i, (task, quality) in enumerate(named_mix(mix).assign(get_suite("mt10").tasks).items()):
        write_synthetic(store, task, quality, episodes=4, lengths=(10,), seed=i, max_episode_steps=10)
    return store


def _random_policy(rng: np.random.Generator):
    return lambda obs: rng.uniform(-1, 1, 4)


def recorded_mt10_store(root, mix="mr10", *, episodes=2, steps=10, seed=0) -> DatasetStore:
    """Real Meta-World episodes of seeded random actions (with their config_index), one dataset per task."""
    store = DatasetStore(root)
    for i, (task, quality) in enumerate(named_mix(mix).assign(get_suite("mt10").tasks).items()):
        env = get_suite("mt10").make_env(task, max_episode_steps=steps)
        policy = _random_policy(np.random.default_rng(seed * 100 + i))
        eps = [record_episode(env, policy, behavior_id=0, seed=seed + i) for _ in range(episodes)]
        store.write(eps, metadata_for(task, quality, seed=seed, max_episode_steps=steps))
        env.close()
    return store


def train_cfg(root, *overrides: str):
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        return compose("train", overrides=[f"data_root={root}", "scale=smoke", "logger=csv", *SMALL_NETS, *overrides])
