"""Where the agent's own online ``z`` lands, against the training ``z`` of its task.

In training every ``z`` comes from the behaviour policies' windows; in evaluation it comes from
the agent's own last ``n`` steps. If the agent's windows look unlike the data's, its ``z`` can
drift away from its task's region, and the agent then acts as it would for another task. Per
task, over every step of the final evaluation:

* ``distance``: the mean distance of the online ``z`` to the task's training centroid, and
  ``train_spread``: the same for the task's training ``z`` (so ``distance / train_spread`` near 1
  says the online ``z`` sits where the data's does);
* ``nearest_is_own``: the share of online ``z`` whose nearest training centroid is their task's.

Under ``episode_mean_embedding`` the context recorded is the one the agent sees, the episode's
running mean of ``z``, against the data's running means.

Example:
    >>> import torch
    >>> class Fixed:  # an online context that always gives task t the code [t, 0]
    ...     def reset(self, task_ids, observation): self.value = torch.stack([task_ids.float(), 0 * task_ids], 1)
    ...     def current(self): return self.value
    ...     def observe(self, action, reward, next_observation): pass
    >>> recorder = RecordingContext(Fixed())
    >>> recorder.reset(torch.tensor([0, 1]), torch.zeros(2, 3))
    >>> _ = recorder.current()
    >>> train_z, train_task = torch.tensor([[0.0, 0.0], [1.0, 0.0]]), torch.tensor([0, 1])
    >>> report = online_embedding_report(recorder, train_z=train_z, train_task=train_task, names=["a", "b"])
    >>> report["mean_nearest_is_own"], report["per_task"]["b"]["distance"]
    (1.0, 0.0)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from srtd_torchrl.conditioning import TaskContext


class RecordingContext:
    """A :class:`~srtd_torchrl.conditioning.TaskContext` that keeps every context it gives, with its row's task."""

    def __init__(self, inner: TaskContext) -> None:
        self.inner = inner
        self.contexts: list[torch.Tensor] = []
        self.task_ids: list[torch.Tensor] = []
        self._task_ids: torch.Tensor | None = None

    def reset(self, task_ids: torch.Tensor, observation: torch.Tensor) -> None:
        self._task_ids = task_ids.clone()
        self.inner.reset(task_ids, observation)

    def current(self) -> torch.Tensor:
        value = self.inner.current()
        self.contexts.append(value.detach().cpu().clone())
        self.task_ids.append(self._task_ids)
        return value

    def observe(self, action: torch.Tensor, reward: torch.Tensor, next_observation: torch.Tensor) -> None:
        self.inner.observe(action, reward, next_observation)


def online_embedding_report(recorder: RecordingContext, *, train_z: torch.Tensor, train_task: torch.Tensor,
                            names: Sequence[str]) -> dict[str, Any]:
    """Per task (``names[task_id]``): online ``z``'s distance to its training centroid and nearest centroid."""
    online, online_task = torch.cat(recorder.contexts), torch.cat(recorder.task_ids)
    trained = sorted(int(t) for t in train_task.unique())
    centroids = torch.stack([train_z[train_task == t].mean(0) for t in trained])
    nearest = torch.tensor(trained)[torch.cdist(online, centroids).argmin(1)]
    per_task = {}
    for task in sorted(int(t) for t in online_task.unique()):
        if task not in trained:
            continue  # a task the data does not have (zero-shot): no centroid of its own
        centre = centroids[trained.index(task)]
        rows = online_task == task
        per_task[names[task]] = {
            "distance": float((online[rows] - centre).norm(dim=1).mean()),
            "train_spread": float((train_z[train_task == task] - centre).norm(dim=1).mean()),
            "nearest_is_own": float((nearest[rows] == task).float().mean()),
            "steps": int(rows.sum()),
        }
    values = list(per_task.values())
    return {"per_task": per_task,
            "mean_nearest_is_own": sum(v["nearest_is_own"] for v in values) / len(values),
            "mean_distance_ratio": sum(v["distance"] / max(v["train_spread"], 1e-8) for v in values) / len(values)}
