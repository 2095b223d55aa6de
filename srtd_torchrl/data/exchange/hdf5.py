"""D4RL-style HDF5: the flat layout d3rlpy and CORL-style loaders read.

Datasets ``observations``, ``actions``, ``rewards``, ``next_observations``, ``terminals``,
``timeouts``, ``infos/success``, ``infos/task_id``, ``infos/env_reward``,
``infos/behavior_id``, ``infos/episode`` (and ``infos/config_index`` where every dataset has
it); metadata as ``metadata/<key>`` (scalars and JSON strings). A whole mix goes into one
file, transitions of each task after the other. Importing splits episodes at ``terminals |
timeouts`` (the last transition ends an episode).

Example:
    >>> export_hdf5([dataset], "reach_mr.hdf5")  # doctest: +SKIP
    >>> import_hdf5("reach_mr.hdf5", store=store, suite="mt10", task="reach-v3", quality="MR")  # doctest: +SKIP
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from srtd_torchrl.atomic import temporary_sibling
from srtd_torchrl.data.dataset import Dataset
from srtd_torchrl.data.exchange.import_checks import (
    check_import,
    recorded_behavior_policies,
    recorded_episode_limit,
)
from srtd_torchrl.data.metadata import DatasetMetadata
from srtd_torchrl.data.store import DatasetStore
from srtd_torchrl.errors import DatasetError
from srtd_torchrl.versions import package_versions

_COLUMNS = {
    "observations": "observation",
    "actions": "action",
    "rewards": ("next", "reward"),
    "next_observations": ("next", "observation"),
    "terminals": ("next", "terminated"),
    "timeouts": ("next", "truncated"),
    "infos/success": ("next", "success"),
    "infos/env_reward": ("next", "env_reward"),
    "infos/task_id": "task_id",
    "infos/behavior_id": "behavior_id",
    "infos/episode": "episode",
}


def export_hdf5(datasets: Sequence[Dataset], path: str | Path) -> Path:
    """Write ``datasets`` (one, or a whole mix) to one D4RL-style HDF5 file, atomically."""
    import h5py

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(path)
    offset = 0
    written = dict(_COLUMNS)
    if all("config_index" in d.data.keys() for d in datasets):  # optional: collected data has it
        written["infos/config_index"] = "config_index"
    columns: dict[str, list[np.ndarray]] = {name: [] for name in written}
    for dataset in datasets:
        data = dataset.data
        for name, key in written.items():
            value = data.get(key).numpy()
            if name == "infos/episode":
                value = value + offset
            columns[name].append(value.squeeze(-1) if value.ndim == 2 and value.shape[-1] == 1 else value)
        offset += dataset.metadata.num_episodes
    with h5py.File(tmp, "w") as handle:
        for name, parts in columns.items():
            handle.create_dataset(name, data=np.concatenate(parts), compression="gzip")
        handle["metadata/format"] = "srtd-torchrl d4rl-style v1"
        handle["metadata/datasets"] = json.dumps([d.metadata.to_dict() for d in datasets])
        handle["metadata/package_versions"] = json.dumps(package_versions())
    os.replace(tmp, path)
    return path


def import_hdf5(path: str | Path, *, store: DatasetStore, suite: str, task: str, quality: str,
                reward_transform: str | None = None, source_name: str = "imported-hdf5") -> Dataset:
    """Read a D4RL-style file and write it into ``store`` as one dataset of ``task`` at ``quality``.

    Only the required D4RL keys must be present; ``infos/*`` are used when there. The file is
    checked whole before anything is written: it must hold one task (its ``infos/task_id``, where
    present, is ``task``'s id in ``suite``; export a mix dataset by dataset to import it), and
    observations and actions of the suite's sizes. ``reward_transform`` is what the file's
    ``metadata/datasets`` records (an export of this package's); given, it must agree with it.
    Without a record and without a value it is ``relative``, the paper's.
    """
    from srtd_torchrl.envs import get_suite

    data = read_hdf5_transitions(path)
    suite_obj = get_suite(suite)
    recorded = _recorded_datasets(path)
    reward_transform = check_import(data, source=path, suite=suite_obj, task=task, reward_transform=reward_transform,
                                    recorded=recorded, record_key="metadata/datasets",
                                    export_hint="srtd-export hdf5 ROOT FILE --task T --quality Q")
    episodes = _episodes_from_flags(data, path)
    meta = DatasetMetadata(
        suite=suite, task=task, task_id=suite_obj.task_id(task), quality=quality,
        observation_dim=data["observation"].shape[-1], action_dim=data["action"].shape[-1],
        max_episode_steps=recorded_episode_limit(recorded, longest=max(e.batch_size[0] for e in episodes),
                                                 source=path, record_key="metadata/datasets"),
        reward_transform=reward_transform, behavior_source=source_name, seed=0,
        behavior_policies=recorded_behavior_policies(recorded, used=data["behavior_id"].unique().tolist(),
                                                     fallback=source_name),
        extra={"imported_from": str(path)},
    )
    return store.write(episodes, meta)


def _recorded_datasets(path: str | Path) -> list[dict]:
    """The dataset metadata an export of this package's records in ``metadata/datasets`` (none otherwise)."""
    import h5py

    with h5py.File(path, "r") as handle:
        if "metadata/datasets" not in handle:
            return []
        raw = handle["metadata/datasets"][()]
    try:
        records = json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
    except ValueError as err:
        raise DatasetError(path, "metadata/datasets", f"not JSON ({err})") from None
    if not isinstance(records, list) or not all(isinstance(r, dict) for r in records):
        raise DatasetError(path, "metadata/datasets", "expected a JSON list of dataset records")
    return records


def read_hdf5_transitions(path: str | Path) -> TensorDict:
    """The file's transitions as a flat TensorDict in the project's keys (missing infos filled).

    ``next_observations`` is required: the observation after an episode's last step is in no other row.
    """
    import h5py

    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, None, "no such file")
    try:
        handle = h5py.File(path, "r")
    except OSError as err:
        raise DatasetError(path, None, f"not an HDF5 file ({err})") from None
    with handle:
        for name in ("observations", "actions", "rewards", "terminals"):
            if name not in handle:
                raise DatasetError(path, name, "missing (a D4RL-style file needs it)")
        n = handle["observations"].shape[0]
        if n == 0:
            raise DatasetError(path, "observations", "no transitions")
        for name in (*_COLUMNS, "next_observations", "infos/config_index"):
            if name in handle and (not isinstance(handle[name], h5py.Dataset) or handle[name].shape[:1] != (n,)):
                raise DatasetError(path, name, f"expected {n} rows, as observations has")
        read = lambda name: torch.as_tensor(np.asarray(handle[name])) if name in handle else None  # noqa: E731
        observation = read("observations").float()
        next_observation = read("next_observations")
        if next_observation is None:  # the next row's observation is right inside an episode, not at its end
            raise DatasetError(path, "next_observations", "missing: the observation after each episode's last step "
                               "is in no other row; export the file with next_observations")
        terminals = read("terminals").bool().reshape(n, 1)
        timeouts = read("timeouts")
        timeouts = torch.zeros(n, 1, dtype=torch.bool) if timeouts is None else timeouts.bool().reshape(n, 1)
        timeouts[-1] |= ~terminals[-1]
        reward = read("rewards").float().reshape(n, 1)
        env_reward, success = read("infos/env_reward"), read("infos/success")
        behavior, task_id, config_index = read("infos/behavior_id"), read("infos/task_id"), read("infos/config_index")
        columns = {} if task_id is None else {"task_id": task_id.long().reshape(n)}
        if config_index is not None:  # lets CDS replay the imported episodes
            columns["config_index"] = config_index.long().reshape(n)
        return TensorDict({
            **columns,
            "observation": observation, "action": read("actions").float(),
            "behavior_id": torch.zeros(n, dtype=torch.int64) if behavior is None else behavior.long(),
            "next": {"observation": next_observation.float(), "reward": reward,
                     "env_reward": reward.clone() if env_reward is None else env_reward.float().reshape(n, 1),
                     "terminated": terminals, "truncated": timeouts & ~terminals,
                     "success": (torch.zeros(n, 1, dtype=torch.bool) if success is None
                                 else success.bool().reshape(n, 1))},
        }, batch_size=[n])


def _episodes_from_flags(data: TensorDict, path: str | Path) -> list[TensorDict]:
    ends = (data["next", "terminated"] | data["next", "truncated"]).squeeze(-1).nonzero().squeeze(-1).tolist()
    if not ends:
        raise DatasetError(path, "terminals", "no episode end (terminals or timeouts) found")
    starts = [0] + [e + 1 for e in ends[:-1]]
    return [data[s: e + 1] for s, e in zip(starts, ends, strict=True)]
