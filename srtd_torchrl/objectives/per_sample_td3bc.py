"""TorchRL's ``TD3BCLoss`` whose per-sample actor loss carries each sample's own BC term.

With ``reduction="none"``, TorchRL's ``TD3BCLoss.actor_loss`` returns
``-lambda Q_1(s_i, pi(s_i)) + bc`` where ``bc`` is the mean squared error over the *whole*
batch: every sample carries the same BC value, and its gradient is the whole batch's. A
per-task average of those values (what PCGrad differentiates) then has the whole batch's BC
gradient in every task's gradient. Here sample ``i`` carries ``mean_j (pi(s_i)_j - a_ij)^2``,
so a task's average is that task's TD3+BC loss, and the batch average is TorchRL's loss
(``tests/objectives/test_per_sample_td3bc.py`` checks the values and gradients). ``lambda =
alpha / mean_i |Q_1|`` stays the batch's, detached; the critic loss is TorchRL's. :meth:`actor_terms`
gives the per-sample ``Q_1`` and BC terms alone, for a caller that computes them on parts of a
batch and takes ``lambda`` over the whole (PCGrad's per-task sub-batches).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from srtd_torchrl.modules import make_deterministic_actor, make_qvalue
    >>> sizes = dict(observation_dim=3, context_dim=2, action_dim=2, hidden=(8,))
    >>> loss = PerSampleTD3BCLoss(actor_network=make_deterministic_actor(**sizes),
    ...     qvalue_network=make_qvalue(**sizes), bounds=(-1.0, 1.0), reduction="none")
    >>> td = TensorDict({"observation": torch.randn(4, 3), "task_context": torch.zeros(4, 2),
    ...     "action": torch.zeros(4, 2)}, [4])
    >>> loss.actor_loss(td)[0].shape
    torch.Size([4])
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.objectives import TD3BCLoss

from srtd_torchrl.objectives.td3bc_lambda import td3bc_lambda


class PerSampleTD3BCLoss(TD3BCLoss):
    """``TD3BCLoss`` with a per-sample behaviour-cloning term in :meth:`actor_loss`; same arguments."""

    def actor_terms(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-sample ``Q_1(s_i, pi(s_i))`` (critic parameters detached) and BC term, each ``[B]``."""
        keys = self.tensor_keys
        actor_td = tensordict.select(*self.actor_network.in_keys, strict=False)
        with self.actor_network_params.to_module(self.actor_network):
            actor_td = self.actor_network(actor_td)
        critic_td = actor_td.select(*self.qvalue_network.in_keys, strict=False)
        with self.qvalue_network_params[0].detach().to_module(self.qvalue_network):  # the first critic
            q = self.qvalue_network(critic_td).get(keys.state_action_value).squeeze(-1)
        return q, (actor_td.get(keys.action) - tensordict.get(keys.action)).pow(2).mean(-1)

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """``-lambda Q_1(s_i, pi(s_i)) + mean_j (pi(s_i)_j - a_ij)^2`` per sample, reduced by ``reduction``."""
        q, bc = self.actor_terms(tensordict)
        lmbd = td3bc_lambda(q, alpha=self.alpha)
        loss = self._reduce_loss(-lmbd * q + bc, tensordict=tensordict,
                                 weights=self._maybe_get_priority_weight(tensordict))
        return loss, {"state_action_value_actor": q.detach(), "bc_loss": bc.mean().detach(), "lmbd": lmbd}
