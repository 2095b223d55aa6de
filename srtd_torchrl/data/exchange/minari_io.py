"""Minari (Farama) datasets from the project's datasets, and back.

Export: one Minari episode per episode, with the observation and action spaces, rewards,
terminations vs truncations, and per-step ``infos`` (``success``, ``env_reward``,
``task_id``, ``behavior_id``); the dataset metadata names the suite, task(s), quality and
behaviour policies (as JSON in ``description``). Needs ``pip install -e ".[export]"``
(``minari`` and ``h5py``; Minari's ``create`` extra, which pulls JAX, is not needed). The
result loads with ``minari.load_dataset``; :func:`minari_replay_buffer` reads it into a TorchRL
buffer (TorchRL 0.14.1's ``MinariExperienceReplay(..., load_from_local_minari=True)`` reads zeros).

Example:
    >>> export_minari([dataset], "srtd/mt10-reach-v3-mr-v0", root="minari_datasets")  # doctest: +SKIP
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from srtd_torchrl.atomic import written_by_a_running_process
from srtd_torchrl.data.dataset import Dataset
from srtd_torchrl.data.exchange.episodes import split_episodes
from srtd_torchrl.data.exchange.import_checks import (
    check_import,
    recorded_behavior_policies,
    recorded_episode_limit,
)
from srtd_torchrl.data.metadata import DatasetMetadata
from srtd_torchrl.data.mix_data import configurations_of
from srtd_torchrl.data.store import DatasetStore
from srtd_torchrl.envs.gymnasium_ids import env_id, env_spec
from srtd_torchrl.errors import DatasetError

STAGING = ".srtd-export.tmp-"  # + the writer's pid: where an export's dataset is made before it is moved into place


def _root(root: str | Path | None) -> None:
    if root is not None:
        os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())


def export_minari(datasets: Sequence[Dataset], dataset_id: str, *, root: str | Path | None = None):
    """Create the Minari dataset ``dataset_id`` (e.g. ``srtd/mt10-mr10-v0``) from ``datasets``, atomically.

    Minari writes it into a staging folder of the datasets root (``.srtd-export.tmp-<pid>``); the finished
    dataset folder is then renamed into place, so a killed export leaves no partial dataset (a later export
    removes the staging folders of writers no longer running).
    """
    import minari
    from minari.storage import get_dataset_path

    _root(root)
    final = get_dataset_path(dataset_id)
    if final.exists():
        raise DatasetError(final, None, f"Minari dataset {dataset_id!r} exists already; delete it or choose another id")
    datasets_root = get_dataset_path()
    for stale in datasets_root.glob(f"{STAGING}*"):
        if not written_by_a_running_process(stale):
            shutil.rmtree(stale, ignore_errors=True)
    staging = datasets_root / f"{STAGING}{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    os.environ["MINARI_DATASETS_PATH"] = str(staging)
    try:
        _create(datasets, dataset_id)
        for parent in reversed(Path(dataset_id).parents[:-1]):  # the namespaces' metadata, where new
            (datasets_root / parent).mkdir(parents=True, exist_ok=True)
            namespace_file = staging / parent / "namespace_metadata.json"
            if namespace_file.exists() and not (datasets_root / parent / namespace_file.name).exists():
                os.replace(namespace_file, datasets_root / parent / namespace_file.name)
        os.replace(staging / dataset_id, final)
    finally:
        os.environ["MINARI_DATASETS_PATH"] = str(datasets_root)
        shutil.rmtree(staging, ignore_errors=True)
    return minari.load_dataset(dataset_id)


def _create(datasets: Sequence[Dataset], dataset_id: str):
    import minari
    from minari.data_collector import EpisodeBuffer

    first = datasets[0].metadata
    buffers = []
    for dataset in datasets:
        for episode in split_episodes(dataset.data):
            step = {key: episode["next", key].squeeze(-1).numpy()
                    for key in ("reward", "terminated", "truncated", "success", "env_reward")}
            obs = torch.cat([episode["observation"], episode["next", "observation"][-1:]]).numpy()
            buffers.append(EpisodeBuffer(
                id=len(buffers), observations=obs, actions=episode["action"].numpy(),
                rewards=step["reward"].astype(np.float64), terminations=step["terminated"],
                truncations=step["truncated"],
                infos={"success": _with_reset(step["success"]), "env_reward": _with_reset(step["env_reward"]),
                       "task_id": _with_reset(episode["task_id"].numpy()),
                       "behavior_id": _with_reset(episode["behavior_id"].numpy()),
                       **({"config_index": _with_reset(episode["config_index"].numpy())}
                          if "config_index" in episode.keys() else {})},
            ))
    description = json.dumps({"srtd_torchrl": [d.metadata.to_dict() for d in datasets],
                               "env_ids": [env_id(d.metadata.suite, d.metadata.task) for d in datasets]})
    return minari.create_dataset_from_buffers(
        dataset_id, buffers, env=_env_spec(datasets),
        observation_space=gym.spaces.Box(-np.inf, np.inf, (first.observation_dim,), np.float32),
        action_space=gym.spaces.Box(-1.0, 1.0, (first.action_dim,), np.float32),
        algorithm_name=f"{first.behavior_source} behaviour policies ({first.quality})",
        author="srtd-torchrl", author_email="srtd-torchrl@users.noreply", code_permalink="srtd-torchrl",
        description=description, data_format="hdf5",
    )


def _env_spec(datasets: Sequence[Dataset]):
    """The env spec of a one-task export (``minari.recover_environment`` rebuilds it); None for several tasks,
    whose ids ``description["env_ids"]`` lists (``gym.make(spec)`` per task, see ``srtd_torchrl.envs.env_spec``)."""
    tasks = {(d.metadata.suite, d.metadata.task) for d in datasets}
    if len(tasks) != 1:
        return None
    meta = datasets[0].metadata
    kwargs = {"max_episode_steps": meta.max_episode_steps, "reward_transform": meta.reward_transform,
              "benchmark_seed": int(meta.extra.get("benchmark_seed", 0))}
    if meta.suite.startswith("mt"):  # Meta-World's: which configurations its episodes used
        kwargs["configurations"] = configurations_of(meta)
    return env_spec(meta.suite, meta.task, **kwargs)


def _with_reset(values: np.ndarray) -> np.ndarray:
    """Minari's infos have one entry per observation: the reset's first (zero), then each step's."""
    return np.concatenate([np.zeros_like(values[:1]), values])


def import_minari(dataset_id: str, *, store: DatasetStore, suite: str, task: str, quality: str,
                  root: str | Path | None = None, reward_transform: str | None = None) -> Dataset:
    """Write the Minari dataset ``dataset_id`` into ``store`` as ``task`` at ``quality``.

    Checked whole first, as :func:`~srtd_torchrl.data.exchange.import_checks.check_import` does: one task
    (``infos/task_id``), the suite's sizes, sound values, and the reward transform that an export of this
    package's records in the dataset's ``description``.
    """

    from srtd_torchrl.envs import get_suite

    source = _load(dataset_id, root)
    episodes = [_episode(e) for e in source.iterate_episodes()]
    if not episodes:
        raise DatasetError(dataset_id, None, "holds no episodes")
    recorded = _recorded_datasets(source)
    reward_transform = check_import(torch.cat(episodes), source=dataset_id, suite=get_suite(suite), task=task,
                                    reward_transform=reward_transform, recorded=recorded, record_key="description",
                                    export_hint="srtd-export minari ROOT ID --task T --quality Q")
    ids = sorted({int(i) for e in episodes for i in e["behavior_id"].unique()})
    meta = DatasetMetadata(
        suite=suite, task=task, task_id=get_suite(suite).task_id(task), quality=quality,
        observation_dim=episodes[0]["observation"].shape[-1], action_dim=episodes[0]["action"].shape[-1],
        max_episode_steps=recorded_episode_limit(recorded, longest=max(e.batch_size[0] for e in episodes),
                                                 source=dataset_id, record_key="description"),
        reward_transform=reward_transform, behavior_source="imported-minari", seed=0,
        behavior_policies=recorded_behavior_policies(recorded, used=ids, fallback="minari"),
        extra={"imported_from": dataset_id},
    )
    return store.write(episodes, meta)


def minari_replay_buffer(dataset_id: str, *, root: str | Path | None = None, batch_size: int = 256
                         ) -> TensorDictReplayBuffer:
    """A TorchRL replay buffer over every transition of the Minari dataset ``dataset_id``, read with Minari.

    The keys are TorchRL's (``observation``, ``action``, ``("next", "observation" | "reward" | "done" |
    "terminated" | "truncated")``, plus ``episode`` and the dataset's per-step ``infos``). TorchRL 0.14.1's own
    ``MinariExperienceReplay(..., load_from_local_minari=True)`` fills its storage in memory, then makes a memmap
    copy with ``memmap_like``, which copies no contents: every sample is zeros.
    """

    source = _load(dataset_id, root)
    episodes = [_episode(e).set("episode", torch.full((len(e.actions),), i)) for i, e in
                enumerate(source.iterate_episodes())]
    if not episodes:
        raise DatasetError(dataset_id, None, "holds no episodes")
    data = torch.cat(episodes)
    data["next", "done"] = data["next", "terminated"] | data["next", "truncated"]
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(data.batch_size[0]), batch_size=batch_size)
    buffer.extend(data)
    return buffer


def _load(dataset_id: str, root: str | Path | None):
    import minari

    _root(root)
    try:
        return minari.load_dataset(dataset_id)
    except Exception as err:  # minari raises several types for a missing or unreadable dataset
        raise DatasetError(dataset_id, None, f"cannot be loaded by Minari ({err})") from None


def _recorded_datasets(source) -> list[dict]:
    """The dataset records an export of this package's keeps in the description (none for other datasets)."""
    try:
        records = json.loads(source.storage.metadata.get("description") or "").get("srtd_torchrl", [])
    except (ValueError, AttributeError):  # another author's free text
        return []
    return [r for r in records if isinstance(r, dict)] if isinstance(records, list) else []


def _episode(source) -> TensorDict:
    n = len(source.actions)
    obs = torch.as_tensor(np.asarray(source.observations), dtype=torch.float32)
    infos = source.infos if isinstance(source.infos, dict) else {}
    info = lambda key, default: torch.as_tensor(np.asarray(infos[key])[1:]) if key in infos else default  # noqa: E731
    reward = torch.as_tensor(np.asarray(source.rewards), dtype=torch.float32).reshape(n, 1)
    task_id, config_index = info("task_id", None), info("config_index", None)
    return TensorDict({
        **({} if task_id is None else {"task_id": task_id.long().reshape(n)}),
        **({} if config_index is None else {"config_index": config_index.long().reshape(n)}),
        "observation": obs[:-1], "action": torch.as_tensor(np.asarray(source.actions), dtype=torch.float32),
        "behavior_id": info("behavior_id", torch.zeros(n)).long(),
        "next": {"observation": obs[1:], "reward": reward,
                 "env_reward": info("env_reward", reward.squeeze(-1)).float().reshape(n, 1),
                 "terminated": torch.as_tensor(np.asarray(source.terminations)).bool().reshape(n, 1),
                 "truncated": torch.as_tensor(np.asarray(source.truncations)).bool().reshape(n, 1),
                 "success": info("success", torch.zeros(n)).bool().reshape(n, 1)},
    }, batch_size=[n])
