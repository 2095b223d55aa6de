"""Write a dataset from episodes, atomically, and load one back with full validation.

A dataset is written into a hidden temporary folder next to its destination, validated,
checksummed, and renamed into place in one step; ``dataset.json`` is the last file written
inside it. A killed writer therefore leaves at most a hidden ``.<name>.tmp-<pid>-<tag>`` folder,
which no loader accepts and :func:`remove_stale_temporaries` cleans once no process of that id
runs (the folder of a writer at work stays).

Example:
    >>> import tempfile, torch
    >>> from tensordict import TensorDict
    >>> T = 3
    >>> episode = TensorDict({
    ...     "observation": torch.zeros(T, 2), "action": torch.zeros(T, 1),
    ...     "behavior_id": torch.zeros(T, dtype=torch.int64),
    ...     "next": {"observation": torch.zeros(T, 2), "reward": torch.zeros(T, 1),
    ...              "env_reward": torch.zeros(T, 1), "success": torch.zeros(T, 1, dtype=torch.bool),
    ...              "terminated": torch.zeros(T, 1, dtype=torch.bool),
    ...              "truncated": torch.tensor([[False], [False], [True]])}}, batch_size=[T])
    >>> meta = DatasetMetadata(suite="mt10", task="reach-v3", task_id=0, quality="MR",
    ...     observation_dim=2, action_dim=1, max_episode_steps=3, reward_transform="relative",
    ...     behavior_source="scripted", seed=0, behavior_policies=(BehaviorPolicy(id=0, name="p"),))
    >>> root = tempfile.TemporaryDirectory()
    >>> written = write_dataset(f"{root.name}/reach-v3/MR", [episode, episode], meta)
    >>> load_dataset(f"{root.name}/reach-v3/MR").metadata.num_transitions
    6
    >>> root.cleanup()
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase

from srtd_torchrl.atomic import write_json_atomic, written_by_a_running_process
from srtd_torchrl.data.checksum import tensor_checksum
from srtd_torchrl.data.format import DATA_DIR, DATASET_JSON, FIELDS, OPTIONAL_FIELDS
from srtd_torchrl.data.metadata import BehaviorPolicy, DatasetMetadata, read_metadata
from srtd_torchrl.data.validation import check_files, validate_tensors
from srtd_torchrl.errors import DatasetError
from srtd_torchrl.versions import package_versions

__all__ = ["BehaviorPolicy", "Dataset", "DatasetMetadata", "load_dataset", "write_dataset"]

TEMP_MARK = ".tmp-"
REPLACED_MARK = ".replaced-"

_EPISODE_KEYS = (
    "observation",
    "action",
    "behavior_id",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "env_reward"),
    ("next", "terminated"),
    ("next", "truncated"),
    ("next", "success"),
)


@dataclass(frozen=True)
class Dataset:
    """A loaded, validated dataset: its folder, its metadata and its memory-mapped tensors."""

    path: Path
    metadata: DatasetMetadata
    data: TensorDictBase


def episodes_to_tensordict(episodes: Sequence[TensorDictBase], *, task_id: int) -> TensorDict:
    """Concatenate episodes into the format's flat layout, numbering episodes and steps.

    Each episode is a TensorDict of batch size ``[T]`` with the keys of ``_EPISODE_KEYS`` (and an
    optional field of the format, kept when every episode has it);
    per-step flags and rewards may be ``[T]`` or ``[T, 1]``. ``done``, ``task_id``, ``episode``
    and ``step_count`` are derived here.
    """
    if not episodes:
        raise DatasetError("episodes", None, "no episodes to write")
    optional = [spec.key for spec in OPTIONAL_FIELDS if all(spec.key in e.keys(True) for e in episodes)]
    parts = []
    for index, episode in enumerate(episodes):
        if episode.batch_dims != 1:
            raise DatasetError(f"episode {index}", None, f"batch size {tuple(episode.batch_size)}, expected [T]")
        length = episode.batch_size[0]
        part = TensorDict({}, batch_size=[length])
        for key in optional:
            part.set(key, episode.get(key))
        for key in _EPISODE_KEYS:
            if key not in episode.keys(include_nested=True):
                name = ".".join(key) if isinstance(key, tuple) else key
                raise DatasetError(f"episode {index}", name, "missing")
            value = episode.get(key)
            if key[0] == "next" and key[1] != "observation" and value.ndim == 1:
                value = value.unsqueeze(-1)
            part.set(key, value)
        part.set(("next", "done"), part.get(("next", "terminated")) | part.get(("next", "truncated")))
        part.set("task_id", torch.full((length,), task_id, dtype=torch.int64))
        part.set("episode", torch.full((length,), index, dtype=torch.int64))
        part.set("step_count", torch.arange(length, dtype=torch.int64))
        parts.append(part)
    data = torch.cat(parts)
    return data.select(*[spec.key for spec in FIELDS], *optional)


def write_dataset(
    path: str | Path,
    episodes: Sequence[TensorDictBase],
    metadata: DatasetMetadata,
    *,
    overwrite: bool = False,
) -> Dataset:
    """Validate ``episodes`` against ``metadata`` and write them atomically to ``path``.

    The writer fills ``num_episodes``, ``num_transitions``, ``checksum`` and
    ``package_versions`` of ``metadata``. An existing dataset at ``path`` is kept unless
    ``overwrite`` is set; even then it is replaced only once the new one is complete.
    """
    path = Path(path)
    _restore_interrupted_overwrite(path)
    if path.exists() and not overwrite:
        raise DatasetError(path, None, "a dataset already exists here (pass overwrite=True to replace it)")
    data = episodes_to_tensordict(episodes, task_id=metadata.task_id)
    metadata = dataclasses.replace(
        metadata,
        num_episodes=len(episodes),
        num_transitions=data.batch_size[0],
        checksum=tensor_checksum(data),
        package_versions=package_versions(),
    )
    validate_tensors(data, metadata, path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}{TEMP_MARK}{os.getpid()}-{uuid.uuid4().hex[:8]}")  # whose write it is
    try:
        data.memmap(tmp / DATA_DIR)
        write_json_atomic(tmp / DATASET_JSON, metadata.to_dict())
        _swap_into_place(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return load_dataset(path, verify_checksum=False)


def load_dataset(path: str | Path, *, verify_checksum: bool = True) -> Dataset:
    """Load the dataset at ``path``, refusing one that does not match the format or its metadata."""
    path = Path(path)
    if TEMP_MARK in path.name:
        raise DatasetError(path, None, "an unfinished write (temporary folder), not a dataset")
    _restore_interrupted_overwrite(path)
    if not path.is_dir():
        raise DatasetError(path, None, "no dataset folder here")
    metadata = read_metadata(path / DATASET_JSON)
    check_files(path / DATA_DIR, metadata)
    try:
        data = TensorDict.load_memmap(path / DATA_DIR)
    except Exception as err:  # tensordict raises several types for unreadable folders
        raise DatasetError(path / DATA_DIR, None, f"cannot be memory-mapped ({err})") from None
    validate_tensors(data, metadata, path)
    if verify_checksum:
        actual = tensor_checksum(data)
        if actual != metadata.checksum:
            raise DatasetError(
                path, "checksum", f"tensors hash to {actual}, dataset.json says {metadata.checksum} (corrupted)"
            )
    return Dataset(path=path, metadata=metadata, data=data)


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Delete what killed writers left directly under ``folder``.

    That is unfinished ``.<name>.tmp-*`` folders, and ``.<name>.replaced-*`` copies whose
    replacement ``<name>`` is complete. A replaced copy without its replacement is restored. A
    temporary whose writer runs now (its name's process id, on this machine) is its writer's and stays.
    """
    folder = Path(folder)
    removed = []
    for child in sorted(folder.glob(f".*{REPLACED_MARK}*")):
        target = folder / child.name[1:].split(REPLACED_MARK)[0]
        _restore_interrupted_overwrite(target)
        if child.exists():
            shutil.rmtree(child, ignore_errors=True)
            removed.append(child)
    for child in sorted(folder.glob(f".*{TEMP_MARK}*")):
        if written_by_a_running_process(child):  # a dataset's or temporary_sibling's, of a writer at work
            continue
        shutil.rmtree(child, ignore_errors=True) if child.is_dir() else child.unlink()
        removed.append(child)
    return removed


def _swap_into_place(tmp: Path, path: Path) -> None:
    # A directory cannot be renamed over a non-empty one, so an overwrite moves the old
    # dataset aside first, under a name that _restore_interrupted_overwrite recognises.
    if not path.exists():
        os.rename(tmp, path)
        return
    old = path.with_name(f".{path.name}{REPLACED_MARK}{uuid.uuid4().hex[:8]}")
    os.rename(path, old)
    os.rename(tmp, path)
    shutil.rmtree(old, ignore_errors=True)


def _restore_interrupted_overwrite(path: Path) -> None:
    """Put back a dataset that an overwrite killed between its two renames moved aside."""
    if path.exists():
        return
    for old in sorted(path.parent.glob(f".{path.name}{REPLACED_MARK}*")):
        os.rename(old, path)
        return
