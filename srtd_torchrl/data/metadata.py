"""``dataset.json``: what a dataset is, who produced it, and the checksum of its tensors.

Example:
    >>> meta = DatasetMetadata(
    ...     suite="mt10", task="reach-v3", task_id=0, quality="MR", observation_dim=39,
    ...     action_dim=4, max_episode_steps=200, reward_transform="relative",
    ...     behavior_source="scripted", seed=0,
    ...     behavior_policies=(BehaviorPolicy(id=0, name="expert"),))
    >>> DatasetMetadata.from_dict(meta.to_dict(), source="dataset.json") == meta
    True
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from srtd_torchrl.data.format import FORMAT_VERSION, QUALITIES
from srtd_torchrl.envs.rewards import REWARD_TRANSFORMS
from srtd_torchrl.errors import DatasetError


@dataclass(frozen=True)
class BehaviorPolicy:
    """One behaviour policy that acted in a dataset, with its measured quality.

    Args:
        id: the value of ``behavior_id`` in the tensors for transitions it produced.
        name: a readable name (``"sac-step-40000"``, ``"scripted-noise-0.5"``).
        training_step: environment steps of training behind it (None when not trained).
        mean_return: mean evaluation return (None when not measured).
        success_rate: evaluation success rate in [0, 1] (None when not measured).
    """

    id: int
    name: str
    training_step: int | None = None
    mean_return: float | None = None
    success_rate: float | None = None


@dataclass(frozen=True)
class DatasetMetadata:
    """The content of ``dataset.json``. Counts, checksum and versions are filled by the writer.

    Args:
        suite: suite name (``mt10``, ``drone``).
        task: task name in the suite.
        task_id: index of ``task`` in the suite.
        quality: one of :data:`~srtd_torchrl.data.format.QUALITIES`.
        observation_dim: size of ``observation``.
        action_dim: size of ``action``.
        max_episode_steps: the env's step limit when the data was collected.
        reward_transform: how ``("next", "reward")`` was made from ``("next", "env_reward")``.
        behavior_source: what produced the data (``sac``, ``scripted``, ``imported``...).
        seed: the seed of the producing run.
        behavior_policies: every policy whose id appears in ``behavior_id``.
        num_episodes: number of episodes.
        num_transitions: number of transitions ``N``.
        checksum: :func:`~srtd_torchrl.data.checksum.tensor_checksum` of ``data/``.
        package_versions: versions of the producing stack.
        format_version: version of this format.
        extra: producer details (which criterion was met, best online return, ...).
    """

    suite: str
    task: str
    task_id: int
    quality: str
    observation_dim: int
    action_dim: int
    max_episode_steps: int
    reward_transform: str
    behavior_source: str
    seed: int
    behavior_policies: tuple[BehaviorPolicy, ...] = ()
    num_episodes: int = 0
    num_transitions: int = 0
    checksum: str = ""
    package_versions: dict[str, str] = field(default_factory=dict)
    format_version: int = FORMAT_VERSION
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["behavior_policies"] = [dataclasses.asdict(p) for p in self.behavior_policies]
        return out

    @classmethod
    def from_dict(cls, raw: Any, *, source: str | Path) -> DatasetMetadata:
        """Parse and type-check ``raw``; raises :class:`DatasetError` naming ``source`` and the key."""
        if not isinstance(raw, dict):
            raise DatasetError(source, None, f"expected a JSON object, got {type(raw).__name__}")
        values: dict[str, Any] = {}
        for spec in dataclasses.fields(cls):
            if spec.name not in raw:
                raise DatasetError(source, spec.name, "missing")
            values[spec.name] = raw[spec.name]
        for key in ("task_id", "observation_dim", "action_dim", "max_episode_steps", "seed",
                    "num_episodes", "num_transitions", "format_version"):
            _expect_int(values[key], source, key)
        for key in ("suite", "task", "quality", "reward_transform", "behavior_source", "checksum"):
            if not isinstance(values[key], str):
                raise DatasetError(source, key, f"expected a string, got {values[key]!r}")
        for key in ("package_versions", "extra"):
            if not isinstance(values[key], dict):
                raise DatasetError(source, key, f"expected an object, got {values[key]!r}")
        if values["format_version"] != FORMAT_VERSION:
            raise DatasetError(
                source, "format_version", f"got {values['format_version']}, expected {FORMAT_VERSION}"
            )
        if values["quality"] not in QUALITIES:
            raise DatasetError(source, "quality", f"got {values['quality']!r}, expected one of {QUALITIES}")
        if values["reward_transform"] not in REWARD_TRANSFORMS:
            raise DatasetError(
                source, "reward_transform",
                f"got {values['reward_transform']!r}, expected one of {REWARD_TRANSFORMS}",
            )
        values["behavior_policies"] = _parse_policies(values["behavior_policies"], source)
        return cls(**values)


def _expect_int(value: Any, source: str | Path, key: str) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise DatasetError(source, key, f"expected a non-negative integer, got {value!r}")


def _parse_policies(raw: Any, source: str | Path) -> tuple[BehaviorPolicy, ...]:
    if not isinstance(raw, list) or not raw:
        raise DatasetError(source, "behavior_policies", f"expected a non-empty list, got {raw!r}")
    names = {f.name for f in dataclasses.fields(BehaviorPolicy)}
    policies = []
    for i, entry in enumerate(raw):
        key = f"behavior_policies[{i}]"
        if not isinstance(entry, dict) or not {"id", "name"} <= entry.keys() or not entry.keys() <= names:
            raise DatasetError(source, key, f"expected an object with keys {sorted(names)}, got {entry!r}")
        _expect_int(entry["id"], source, f"{key}.id")
        policies.append(BehaviorPolicy(**entry))
    ids = [p.id for p in policies]
    if len(set(ids)) != len(ids):
        raise DatasetError(source, "behavior_policies", f"duplicate ids {ids}")
    return tuple(policies)


def read_metadata(path: Path) -> DatasetMetadata:
    """Read and type-check ``dataset.json`` at ``path``."""
    if not path.is_file():
        raise DatasetError(path, None, "missing (an interrupted write leaves none; re-create the dataset)")
    try:
        raw = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DatasetError(path, None, f"not valid JSON ({err})") from None
    return DatasetMetadata.from_dict(raw, source=path)
