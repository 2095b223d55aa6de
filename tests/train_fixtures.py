"""A tiny MT10 store of synthetic datasets, and the real `train` config shrunk to fit it."""

from __future__ import annotations

from hydra import compose, initialize_config_module

from srtd_torchrl.config import CONFIG_MODULE, named_mix
from srtd_torchrl.data import DatasetStore
from srtd_torchrl.envs import get_suite
from tests.conftest import write_synthetic

SMALL_NETS = ["method.hidden=[32,32]", "scale.train.eval_episodes=1", "env.max_episode_steps=10"]


def synthetic_mt10_store(root, mix="mr5_rp3_me2") -> DatasetStore:
    store = DatasetStore(root)
    for i, (task, quality) in enumerate(named_mix(mix).assign(get_suite("mt10").tasks).items()):
        write_synthetic(store, task, quality, episodes=4, lengths=(10,), seed=i, max_episode_steps=10)
    return store


def train_cfg(root, *overrides: str):
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        return compose("train", overrides=[f"data_root={root}", "scale=smoke", "logger=csv", *SMALL_NETS, *overrides])
