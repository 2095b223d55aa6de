"""CDS, Conservative Data Sharing (Yu et al. 2021), on the fused CQL with one-hot task conditioning.

Each update also offers every transition of the batch to one other task, drawn uniformly,
relabelled with that task's reward (the batch's ``("next", "task_rewards")`` column, see
:mod:`srtd_torchrl.data.task_rewards`) and that task's one-hot context. A relabelled transition
is shared when its conservative Q-value under the target task, ``min_k Q_k(s, a, i)`` of the CQL
critics, reaches the ``percentile``-th percentile of the Q-values of the target task's own
transitions in the batch (the practical CDS rule). The CQL step then runs on the own and the
shared transitions together.

CDS knows every task's reward function (it relabels with Meta-World's rewards); SRTD does not
(appendix C.5). Compare the two with that in mind.

Example:
    >>> method = CDS(observation_dim=39, context_dim=10, action_dim=4)  # doctest: +SKIP
    >>> method.update(batch)["shared_fraction"]  # doctest: +SKIP
"""

from __future__ import annotations

from typing import Annotated, Any

import torch
from tensordict import TensorDictBase

from srtd_torchrl.data.task_rewards import TASK_REWARDS_KEY
from srtd_torchrl.methods.fused_cql import FusedCQL
from srtd_torchrl.modules.agents import TASK_CONTEXT
from srtd_torchrl.settings import Range, checked


@checked
class CDS(FusedCQL):
    """CQL on the batch plus the relabelled transitions that pass the conservative threshold.

    Keyword Args:
        percentile: the target task's own Q-value percentile a shared transition must reach (0..100).
        **cql: everything :class:`~srtd_torchrl.methods.FusedCQL` takes; ``context_dim`` is the number
            of tasks (one-hot conditioning).
    """

    def __init__(self, *, percentile: Annotated[float, Range(low=0, high=100)] = 50.0, **cql: Any) -> None:
        super().__init__(**cql)
        self.percentile = percentile
        self.num_tasks = int(cql["context_dim"])

    def relabel(self, batch: TensorDictBase) -> TensorDictBase:
        """The batch offered to other tasks: a uniform other task each, its reward and context."""
        task = batch.get("task_id")
        target = (task + torch.randint(1, self.num_tasks, task.shape, device=task.device)) % self.num_tasks
        shared = batch.clone()
        context = torch.nn.functional.one_hot(target, self.num_tasks).to(batch.get(TASK_CONTEXT).dtype)
        rewards = batch.get(TASK_REWARDS_KEY)
        shared.set("task_id", target)
        shared.set(TASK_CONTEXT, context)
        shared.set(("next", TASK_CONTEXT), context)
        shared.set(("next", "reward"), rewards.gather(-1, target.unsqueeze(-1)))
        return shared

    @torch.no_grad()
    def conservative_q(self, batch: TensorDictBase) -> torch.Tensor:
        """``min_k Q_k(s, a, context)`` of the CQL critics, ``[B]``."""
        keys = self.loss_module.tensor_keys
        critics = self.loss_module.qvalue_network
        return critics(*(batch.get(k) for k in (keys.observation, keys.task_context, keys.action))).amin(0).squeeze(-1)

    def share(self, batch: TensorDictBase) -> tuple[TensorDictBase, torch.Tensor]:
        """The relabelled transitions that pass their target task's threshold, and the kept mask."""
        shared = self.relabel(batch)
        own_q, shared_q = self.conservative_q(torch.cat([batch, shared])).split(batch.shape[0])  # one critic pass
        task, target = batch.get("task_id"), shared.get("task_id")
        threshold = torch.full((self.num_tasks,), float("inf"), device=own_q.device)
        for i in range(self.num_tasks):
            own = own_q[task == i]
            if own.numel():
                threshold[i] = torch.quantile(own, self.percentile / 100.0)
        keep = shared_q >= threshold[target]
        return shared[keep], keep

    def _update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        shared, keep = self.share(batch)
        losses = super()._update(torch.cat([batch, shared]))
        return losses | {"shared_fraction": keep.float().mean()}
