"""Every transition's reward under every task of its suite: the ``("next", "task_rewards")`` column.

CDS shares a transition of task j with task i under task i's reward. This computes, for a
loaded Meta-World mix, ``[N, num_tasks]`` rewards with the mix's reward transform applied per
episode and per task, exactly as collection transformed the recorded rewards. The column of the
transition's own task therefore equals ``("next", "reward")``. The relabelling itself
(:class:`~srtd_torchrl.envs.relabel.MetaWorldRelabeller`) replays every episode. Its result is
cached per dataset, inside the dataset's folder
(``task_rewards-<checksum>.pt``, written atomically), so seeds and reruns pay for it once, and
an overwritten dataset takes its stale cache with it.

Example:
    >>> mix = load_mix(DatasetStore("data"), MixSpec.from_config(cfg), suite="mt10")  # doctest: +SKIP
    >>> mix.data.set(TASK_REWARDS_KEY, task_rewards(mix))  # doctest: +SKIP
"""

from __future__ import annotations

import os
from pathlib import Path

import torch
from tqdm import tqdm

from srtd_torchrl.atomic import temporary_sibling
from srtd_torchrl.data.dataset import Dataset
from srtd_torchrl.data.mix_data import MixData
from srtd_torchrl.envs.relabel import MetaWorldRelabeller
from srtd_torchrl.envs.rewards import make_reward_transform
from srtd_torchrl.errors import DatasetError

TASK_REWARDS_KEY = ("next", "task_rewards")


def task_rewards(mix: MixData, *, benchmark_seed: int = 0, configurations: str = "mt1", progress: bool = True
                 ) -> torch.Tensor:
    """``[N, num_tasks]`` float32 rewards of the mix's transitions (in ``mix.data`` order)."""
    meta = mix.datasets[0].metadata
    relabeller = MetaWorldRelabeller(mix.suite, max_episode_steps=meta.max_episode_steps,
                                     benchmark_seed=benchmark_seed, configurations=configurations)
    bar = tqdm(total=sum(d.metadata.num_episodes for d in mix.datasets), unit="ep", desc="relabel rewards",
               disable=not progress, dynamic_ncols=True)
    try:
        parts = []
        for dataset in mix.datasets:
            parts.append(_dataset_task_rewards(dataset, relabeller, bar))
        return torch.cat(parts)
    finally:
        bar.close()
        relabeller.close()


def _cache_path(dataset: Dataset, tasks: tuple[str, ...]) -> Path:
    return dataset.path / f"task_rewards-{dataset.metadata.checksum[:16]}-{len(tasks)}.pt"


def _dataset_task_rewards(dataset: Dataset, relabeller: MetaWorldRelabeller, bar: tqdm) -> torch.Tensor:
    tasks = relabeller.suite.tasks
    n = dataset.metadata.num_transitions
    cache = _cache_path(dataset, tasks)
    if cache.exists():
        try:
            cached = torch.load(cache, weights_only=True)
        except Exception:  # a damaged cache is recomputed, never trusted
            cached = None
        if isinstance(cached, torch.Tensor) and cached.shape == (n, len(tasks)) and cached.isfinite().all():
            bar.update(dataset.metadata.num_episodes)
            return cached
    data = dataset.data
    if "config_index" not in data.keys():
        raise DatasetError(dataset.path / "data", "config_index", "missing: relabelling replays each episode from "
                           "its configuration; re-collect this dataset (srtd-collect writes config_index)")
    episode = data["episode"]
    ends = torch.nonzero(episode[1:] != episode[:-1]).squeeze(-1).add(1).tolist() + [n]
    out = torch.empty(n, len(tasks), dtype=torch.float32)
    start = 0
    for end in ends:
        raw = relabeller.episode_raw_rewards(
            dataset.metadata.task, config_index=int(data["config_index"][start]),
            actions=data["action"][start:end].numpy(), next_observations=data["next", "observation"][start:end].numpy(),
            targets=tasks, source=dataset.path / "data",
        )
        for j in range(len(tasks)):
            transform = make_reward_transform(dataset.metadata.reward_transform)
            transform.reset()
            out[start:end, j] = torch.tensor([transform(r) for r in raw[:, j]], dtype=torch.float32)
        bar.update(1)
        start = end
    tmp = temporary_sibling(cache)
    torch.save(out, tmp)
    os.replace(tmp, cache)
    return out
