"""What an import checks of outside data before it writes anything: one task, the suite's sizes, sound
values, and the reward transform the source records.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from srtd_torchrl.envs import get_suite
    >>> data = TensorDict({"observation": torch.zeros(3, 39), "action": torch.zeros(3, 4),
    ...                    "next": {"observation": torch.zeros(3, 39), "reward": torch.zeros(3, 1),
    ...                             "env_reward": torch.zeros(3, 1)}}, [3])
    >>> check_import(data, source="in.hdf5", suite=get_suite("mt10"), task="reach-v3", reward_transform=None,
    ...              recorded=[{"reward_transform": "scaled"}], record_key="metadata/datasets", export_hint="...")
    'scaled'
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDictBase

from srtd_torchrl.data.metadata import BehaviorPolicy
from srtd_torchrl.envs import Suite
from srtd_torchrl.errors import DatasetError

FLOATS = (("observations", "observation"), ("actions", "action"), ("rewards", ("next", "reward")),
          ("next_observations", ("next", "observation")), ("infos/env_reward", ("next", "env_reward")))


def check_import(data: TensorDictBase, *, source: str | Path, suite: Suite, task: str, reward_transform: str | None,
                 recorded: list[dict[str, Any]], record_key: str, export_hint: str) -> str:
    """Refuse ``data`` (flat transitions, with ``task_id`` where the source has it) that an import would have to
    guess about, naming ``source`` and the source's own key; returns the reward transform to record.

    ``recorded`` holds the dataset records the source carries (this package's exports write them under
    ``record_key``); ``reward_transform``, when given, must agree with theirs, and without either it is
    ``relative``, the paper's. ``export_hint`` says how to export a mix so that each dataset imports alone.
    """
    task_ids = data.get("task_id").unique().tolist() if "task_id" in data.keys() else []
    if len(task_ids) > 1:
        raise DatasetError(source, "infos/task_id", f"holds transitions of {len(task_ids)} tasks (ids {task_ids}); "
                           f"a dataset is one task: export the mix's datasets one by one ({export_hint}) and import "
                           "each")
    if task_ids and task_ids[0] != suite.task_id(task):
        raise DatasetError(source, "infos/task_id", f"{task_ids[0]}, but --task {task} is id {suite.task_id(task)} "
                           f"in {suite.name}")
    for key, field, width in (("observations", "observation", suite.observation_dim),
                              ("next_observations", ("next", "observation"), suite.observation_dim),
                              ("actions", "action", suite.action_dim)):
        shape = tuple(data.get(field).shape)
        if len(shape) != 2 or shape[1] != width:
            got = f"{shape[1]} wide" if len(shape) == 2 else f"of shape {list(shape)}"
            raise DatasetError(source, key, f"{got}, but {suite.name}'s are {width} wide")
    for key, field in FLOATS:
        bad = ~torch.isfinite(data.get(field))
        if bad.any():
            raise DatasetError(source, key, f"non-finite value (NaN or inf) at row {int(bad.nonzero()[0, 0])}")
    action = data.get("action").abs()
    if (action > 1.0).any():
        raise DatasetError(source, "actions", f"values outside [-1, 1] (max |a| = {action.max():.3g})")
    transforms = {r.get("reward_transform") for r in recorded} - {None}
    if len(transforms) > 1 or (reward_transform is not None and transforms and transforms != {reward_transform}):
        expected = repr(reward_transform) if reward_transform else "one"
        raise DatasetError(source, record_key, f"records reward_transform {sorted(transforms)}, expected {expected}")
    return reward_transform or (transforms.pop() if transforms else "relative")


def recorded_episode_limit(recorded: list[dict[str, Any]], *, longest: int, source: str | Path, record_key: str) -> int:
    """The step limit the source records (its episodes must fit it), else its longest episode's length."""
    limits = {r.get("max_episode_steps") for r in recorded} - {None}
    if not limits:
        return longest
    if len(limits) > 1 or not all(isinstance(x, int) for x in limits) or longest > next(iter(limits)):
        raise DatasetError(source, record_key, f"records max_episode_steps {sorted(limits, key=str)}, expected one "
                           f"integer of at least {longest} (the longest episode)")
    return limits.pop()


def recorded_behavior_policies(recorded: list[dict[str, Any]], *, used: list[int], fallback: str
                               ) -> tuple[BehaviorPolicy, ...]:
    """The source's records of the behaviour policies whose ids its transitions use (names, training steps,
    returns, success rates), where it has one for each; else ``<fallback>-<id>`` with nothing measured."""
    known = {}
    for record in recorded:
        for policy in record.get("behavior_policies") or []:
            try:
                known[int(policy["id"])] = BehaviorPolicy(**policy)
            except (KeyError, TypeError, ValueError):  # a record of another shape: not used
                return tuple(BehaviorPolicy(id=i, name=f"{fallback}-{i}") for i in used)
    if all(i in known for i in used):
        return tuple(known[i] for i in used)
    return tuple(BehaviorPolicy(id=i, name=f"{fallback}-{i}") for i in used)
