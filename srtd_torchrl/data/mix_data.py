"""Assemble a mix from the store: one validated, concatenated TensorDict over all its tasks.

Everything is checked before any training can start: the mix fits the suite, every dataset
it names exists (all missing ones are listed at once), each loads and validates, and each
matches the suite (task id, observation and action sizes) and the others (reward transform).

The assembled data has the format's keys (an optional one, such as ``config_index``, only when
every dataset has it) plus two computed at load:

* ``quality`` (float32 ``[N, 1]``): R(s, a), the discounted return of the transition's episode
  (:func:`~srtd_torchrl.data.quality.episode_discounted_return`, gamma configurable);
* ``global_episode`` (int64 ``[N]``): an episode id unique across the whole mix.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import torch
from tensordict import TensorDict

from srtd_torchrl.data.dataset import Dataset
from srtd_torchrl.data.format import FIELDS, OPTIONAL_FIELDS
from srtd_torchrl.data.metadata import DatasetMetadata
from srtd_torchrl.data.mix import MixSpec
from srtd_torchrl.data.quality import episode_discounted_return
from srtd_torchrl.data.samplers import GLOBAL_EPISODE_KEY, episode_bounds
from srtd_torchrl.data.store import DatasetStore
from srtd_torchrl.envs.suites import Suite, get_suite
from srtd_torchrl.errors import MixError

QUALITY_KEY = "quality"


def configurations_of(meta: DatasetMetadata) -> str:
    """The env configurations a collected dataset's episodes use (``extra.configurations``; ``mt1`` before it
    was recorded)."""
    return str(meta.extra.get("configurations", "mt1"))


@dataclass(frozen=True)
class MixData:
    """A loaded mix: its spec, suite, task-to-quality assignment, datasets and joined tensors."""

    spec: MixSpec
    suite: Suite
    assignment: dict[str, str]
    datasets: tuple[Dataset, ...]
    data: TensorDict

    @property
    def observation_dim(self) -> int:
        return self.datasets[0].metadata.observation_dim

    @property
    def action_dim(self) -> int:
        return self.datasets[0].metadata.action_dim

    @property
    def fingerprint(self) -> list[dict[str, str]]:
        """Which datasets the mix joined, in its order: each one's task, quality, behaviour source and the
        checksum of its tensors (``dataset.json``'s, verified when it was loaded)."""
        return [{"task": d.metadata.task, "quality": d.metadata.quality, "behavior_source": d.metadata.behavior_source,
                 "checksum": d.metadata.checksum} for d in self.datasets]

    @cached_property
    def episode_bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        """First and last index of each transition's episode in :attr:`data`."""
        return episode_bounds(self.data.get(GLOBAL_EPISODE_KEY))


def load_mix(
    store: DatasetStore,
    spec: MixSpec,
    *,
    suite: Suite | str | None = None,
    gamma: float = 0.99,
    verify_checksum: bool = True,
) -> MixData:
    """Load every dataset of ``spec`` from ``store`` and join them.

    Args:
        store: the dataset store.
        spec: the mix.

    Keyword Args:
        suite: the suite to train on (default: the mix's own); must be the mix's suite.
        gamma: discount of the per-transition quality estimate (authors' code: 0.99).
        verify_checksum: recompute each dataset's checksum (on by default).
    """
    suite = get_suite(spec.suite) if suite is None else get_suite(suite) if isinstance(suite, str) else suite
    if suite.name != spec.suite:
        raise MixError(spec.source, "suite", f"the mix is for {spec.suite!r}, the run uses env {suite.name!r}")
    assignment = spec.assign(suite.tasks)
    missing = [
        str(store.path(suite.name, task, quality))
        for task, quality in assignment.items()
        if not store.exists(suite.name, task, quality)
    ]
    if missing:
        raise MixError(
            spec.source, "datasets",
            f"{len(missing)} dataset(s) missing from {store.root}: {', '.join(missing)} "
            "(collect them with srtd-collect)",
        )
    datasets = tuple(
        store.load(suite.name, task, quality, verify_checksum=verify_checksum)
        for task, quality in assignment.items()
    )
    _check_compatible(datasets, suite)
    keys = [spec.key for spec in FIELDS]
    keys += [spec.key for spec in OPTIONAL_FIELDS if all(spec.key in d.data.keys(True) for d in datasets)]
    parts, offset = [], 0
    for dataset in datasets:
        part = dataset.data.select(*keys).to_tensordict()
        episode = part.get("episode")
        part.set(GLOBAL_EPISODE_KEY, episode + offset)
        quality = episode_discounted_return(
            part.get(("next", "reward")).squeeze(-1), episode, part.get("step_count"), gamma=gamma
        )
        part.set(QUALITY_KEY, quality.unsqueeze(-1))
        offset += dataset.metadata.num_episodes
        parts.append(part)
    return MixData(spec=spec, suite=suite, assignment=assignment, datasets=datasets, data=torch.cat(parts))


def _check_compatible(datasets: tuple[Dataset, ...], suite: Suite) -> None:
    first = datasets[0].metadata
    for dataset in datasets:
        meta, where = dataset.metadata, dataset.path / "dataset.json"
        expected_id = suite.task_id(meta.task)
        if meta.task_id != expected_id:
            raise MixError(
                where, "task_id", f"got {meta.task_id}, expected {expected_id} ({meta.task} in {suite.name})"
            )
        for key, want in (("observation_dim", suite.observation_dim), ("action_dim", suite.action_dim)):
            if getattr(meta, key) != want:
                raise MixError(where, key, f"got {getattr(meta, key)!r}, expected {want!r} like the rest of the mix")
        checks = [(key, getattr(meta, key), getattr(first, key))
                  for key in ("reward_transform", "max_episode_steps", "behavior_source")]
        if "benchmark_seed" in meta.extra and "benchmark_seed" in first.extra:  # srtd-collect's env configurations
            checks.append(("extra.benchmark_seed", meta.extra["benchmark_seed"], first.extra["benchmark_seed"]))
            checks.append(("extra.configurations", configurations_of(meta), configurations_of(first)))
        for key, got, want in checks:
            if got != want:
                raise MixError(where, key, f"got {got!r}, expected {want!r} as {datasets[0].path / 'dataset.json'} "
                               "has: a mix's datasets must agree on it")
