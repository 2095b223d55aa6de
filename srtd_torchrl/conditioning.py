"""How the agent is told the task: the ``task_context`` key, in training and in evaluation.

A conditioning does two things with one rule: it annotates the training data with
``task_context`` for ``t`` and ``("next", "task_context")`` for ``t + 1`` (once, before the
replay buffer is built), and it gives the evaluator a :class:`TaskContext` that produces the
same vector online. One-hot baselines use :class:`OneHotConditioning`; the embedding methods
(SRTD, TE) add their own, computing ``z`` from the agent's last ``n`` steps.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> data = TensorDict({"task_id": torch.tensor([0, 2])}, [2])
    >>> OneHotConditioning(num_tasks=3).annotate(data)
    >>> data["next", "task_context"].tolist()
    [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
"""

from __future__ import annotations

from typing import Protocol

import torch
from tensordict import TensorDictBase

from srtd_torchrl.modules import TASK_CONTEXT

CONDITIONINGS = ("one_hot", "embedding")  # a method config's ``conditioning``: one-hot ids, or SRTD/TE's z


class TaskContext(Protocol):
    """Online ``task_context`` for a batch of envs, one per row."""

    def reset(self, task_ids: torch.Tensor, observation: torch.Tensor) -> None:
        """New episodes start in every row."""

    def current(self) -> torch.Tensor:
        """``[B, context_dim]`` for the observation the agent is about to act on."""

    def observe(self, action: torch.Tensor, reward: torch.Tensor, next_observation: torch.Tensor) -> None:
        """The step each row just took."""


class Conditioning(Protocol):
    dim: int

    def annotate(self, data: TensorDictBase) -> None:
        """Write ``task_context`` and ``("next", "task_context")`` into ``data`` in place."""

    def online(self) -> TaskContext:
        """A fresh online context for evaluation."""


class OneHotConditioning:
    """``task_context = one_hot(task_id)`` (the one-hot baselines)."""

    def __init__(self, *, num_tasks: int) -> None:
        self.dim = num_tasks

    def encode(self, task_id: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.one_hot(task_id.long(), self.dim).to(torch.float32)

    def annotate(self, data: TensorDictBase) -> None:
        one_hot = self.encode(data.get("task_id"))
        data.set(TASK_CONTEXT, one_hot)
        data.set(("next", TASK_CONTEXT), one_hot.clone())

    def online(self) -> TaskContext:
        return _OneHotContext(self)


def make_conditioning(name: str, *, num_tasks: int) -> Conditioning:
    """The conditioning a method's config names (``conditioning: one_hot``)."""
    from srtd_torchrl.errors import SrtdError

    if name == "one_hot":
        return OneHotConditioning(num_tasks=num_tasks)
    raise SrtdError("conf/method", "conditioning", f"got {name!r}, expected 'one_hot'")


class _OneHotContext:
    def __init__(self, conditioning: OneHotConditioning) -> None:
        self.conditioning = conditioning
        self.value: torch.Tensor | None = None

    def reset(self, task_ids: torch.Tensor, observation: torch.Tensor) -> None:
        self.value = self.conditioning.encode(task_ids)

    def current(self) -> torch.Tensor:
        return self.value

    def observe(self, action: torch.Tensor, reward: torch.Tensor, next_observation: torch.Tensor) -> None:
        pass
