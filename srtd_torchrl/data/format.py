"""The dataset format: the one home of the dataset keys, dtypes and shapes (TorchRL's TED layout).

One dataset = one task x one quality. On disk it is a folder holding ``dataset.json``
(:class:`~srtd_torchrl.data.metadata.DatasetMetadata`) and ``data/``, a TensorDict saved with
``memmap`` whose leaves are :data:`FIELDS`. Transitions are stored episode after episode, each
episode's steps in order.

Example:
    >>> [f.name for f in FIELDS][:3]
    ['observation', 'action', 'next.observation']
    >>> field("action").shape(n=10, observation_dim=39, action_dim=4)
    (10, 4)
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

FORMAT_VERSION = 1

QUALITIES = ("MR", "RP", "ME", "MIX-EPI")
"""Quality labels: Medium-Replay, Replay, Medium-Expert, mixed within episode (appendix A.1, C.3)."""

DATASET_JSON = "dataset.json"
DATA_DIR = "data"

TASK_CONTEXT = "task_context"
"""Not stored: the key a conditioning writes into the loaded data (and the agent reads): the one-hot id or ``z``."""


@dataclass(frozen=True)
class Field:
    """One tensor of the format.

    Args:
        key: TensorDict key (a string or a nested tuple).
        dtype: required dtype.
        trailing: trailing dimension after ``N``: ``"obs"``, ``"act"``, ``1`` or ``None`` (none).
        meaning: what the tensor holds.
    """

    key: str | tuple[str, ...]
    dtype: torch.dtype
    trailing: str | int | None
    meaning: str

    @property
    def name(self) -> str:
        """Dotted name used in messages (``next.reward``)."""
        return ".".join(self.key) if isinstance(self.key, tuple) else self.key

    def shape(self, *, n: int, observation_dim: int, action_dim: int) -> tuple[int, ...]:
        """The required shape for ``n`` transitions."""
        if self.trailing is None:
            return (n,)
        extra = {"obs": observation_dim, "act": action_dim}.get(self.trailing, self.trailing)
        return (n, int(extra))


FIELDS: tuple[Field, ...] = (
    Field("observation", torch.float32, "obs", "s_t"),
    Field("action", torch.float32, "act", "a_t, in [-1, 1]"),
    Field(("next", "observation"), torch.float32, "obs", "s_{t+1}"),
    Field(("next", "reward"), torch.float32, 1, "training reward (after the reward transform)"),
    Field(("next", "env_reward"), torch.float32, 1, "the environment's raw reward"),
    Field(("next", "done"), torch.bool, 1, "terminated or truncated"),
    Field(("next", "terminated"), torch.bool, 1, "a terminal state was reached"),
    Field(("next", "truncated"), torch.bool, 1, "the episode hit its time limit"),
    Field(("next", "success"), torch.bool, 1, "the environment's success flag"),
    Field("task_id", torch.int64, None, "index into the suite's task list"),
    Field("episode", torch.int64, None, "episode id, 0..E-1 in storage order"),
    Field("step_count", torch.int64, None, "t inside its episode"),
    Field("behavior_id", torch.int64, None, "id of the behaviour policy that acted"),
)

OPTIONAL_FIELDS: tuple[Field, ...] = (
    Field("config_index", torch.int64, None, "the episode's env configuration (Meta-World: 0..49; -1: none); "
          "lets a replay of the actions rebuild every simulator state (CDS relabelling)"),
)
"""Written by collection since format 1 gained them; checked when present, never required."""

FLOAT_FIELDS = tuple(f for f in FIELDS if f.dtype.is_floating_point)


def field(name: str) -> Field:
    """The :class:`Field` with dotted name ``name``."""
    for candidate in (*FIELDS, *OPTIONAL_FIELDS):
        if candidate.name == name:
            return candidate
    raise KeyError(name)
