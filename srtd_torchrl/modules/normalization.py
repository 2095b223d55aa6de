"""Observation z-scoring inside the networks: one mean and std for all tasks, or one per task.

``global`` is what the authors' SRTD agent does (one mean and std over every task's data);
``per_task`` is what their one-hot baselines do (each task's own statistics). Both divide by
``std + eps``, as their code does. Per-task statistics are picked by the one-hot task id that
leads the task context, so they need a one-hot conditioning (``one_hot``, ``one_hot_embedding``).
The statistics are buffers: they travel with the checkpoint.

Example:
    >>> import torch
    >>> observation, task_id = torch.tensor([[1.0], [3.0], [10.0], [30.0]]), torch.tensor([0, 0, 1, 1])
    >>> norm = ObservationNormalizer.from_data(observation, task_id=task_id, num_tasks=2)
    >>> one_hot = torch.nn.functional.one_hot(task_id, 2).float()
    >>> [round(v, 2) for v in norm(observation, one_hot).squeeze(1).tolist()]
    [-0.71, 0.71, -0.71, 0.71]
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated

import torch
from torch import nn

from srtd_torchrl.settings import OneOf, checked

NORMALIZATIONS = ("none", "global", "per_task")  # scale.train.normalize_observations


class ObservationNormalizer(nn.Module):
    """``(obs - loc) / scale``, with ``loc`` and ``scale`` ``[obs_dim]`` or, per task, ``[num_tasks, obs_dim]``.

    Args:
        loc: the mean, per dimension (and per task).
        scale: the divisor, per dimension (and per task), already including ``eps``.
    """

    def __init__(self, loc: torch.Tensor, scale: torch.Tensor) -> None:
        super().__init__()
        if loc.shape != scale.shape or loc.dim() not in (1, 2):
            raise ValueError(f"loc and scale: got shapes {tuple(loc.shape)} and {tuple(scale.shape)}, expected one "
                             "shape, [obs_dim] or [num_tasks, obs_dim]")
        self.register_buffer("loc", loc.detach().clone().float())
        self.register_buffer("scale", scale.detach().clone().float())

    @property
    def per_task(self) -> bool:
        return self.loc.dim() == 2

    @classmethod
    def from_data(cls, observation: torch.Tensor, *, task_id: torch.Tensor | None = None, num_tasks: int | None = None,
                  eps: float = 1e-3) -> ObservationNormalizer:
        """Statistics of ``[N, obs_dim]`` observations: global, or per task where ``task_id`` is given."""
        if task_id is None:
            return cls(observation.mean(0), observation.std(0) + eps)
        rows = [observation[task_id == task] for task in range(num_tasks)]
        if any(len(r) < 2 for r in rows):
            raise ValueError(f"per-task statistics need 2 or more observations of each of the {num_tasks} tasks")
        return cls(torch.stack([r.mean(0) for r in rows]), torch.stack([r.std(0) for r in rows]) + eps)

    def forward(self, observation: torch.Tensor, task_context: torch.Tensor) -> torch.Tensor:
        if not self.per_task:
            return (observation - self.loc) / self.scale
        one_hot = task_context[..., : self.loc.shape[0]]  # the one-hot id leads the context
        return (observation - one_hot @ self.loc) / (one_hot @ self.scale)


def normalized_concat(normalizer: ObservationNormalizer | None, inputs: Sequence[torch.Tensor]) -> torch.Tensor:
    """``cat(inputs, -1)``, its first input (the observation) through ``normalizer(observation, task_context)``
    first where there is one."""
    first, *rest = inputs
    if normalizer is not None:
        first = normalizer(first, rest[0])
    return torch.cat([first, *rest], dim=-1)


@checked
def make_normalizer(mode: Annotated[str, OneOf(NORMALIZATIONS)], *, observation: torch.Tensor, task_id: torch.Tensor,
                    num_tasks: int) -> ObservationNormalizer | None:
    """The normalizer ``scale.train.normalize_observations`` names, from the training observations."""
    if mode == "none":
        return None
    return ObservationNormalizer.from_data(observation, task_id=task_id if mode == "per_task" else None,
                                           num_tasks=num_tasks)
