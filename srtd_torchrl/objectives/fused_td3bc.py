"""TD3+BC's loss with fused twin critics: the math of TorchRL's ``TD3BCLoss``, fewer kernels.

The critics are one :class:`~srtd_torchrl.modules.EnsembleMLP` (both evaluated by one batched
matrix multiply per layer; a :class:`~srtd_torchrl.modules.BodyEnsemble` vmaps any other body,
such as Soft Modularization's), the networks are called on tensors rather than through TensorDict
plumbing, target networks are plain frozen copies updated with one fused ``lerp`` per group,
and ``precision="bf16"`` runs the networks under CPU/GPU autocast (bfloat16 matrix multiplies,
on a CPU's AMX units where it has them) while every loss is reduced in float32.

With the same weights and the same random state it returns TorchRL's ``TD3BCLoss`` values
(``tests/objectives/test_fused_td3bc.py`` checks both losses and their gradients):

* critic: ``sum_k mean_b (Q_k(s, a) - y)^2`` with ``y = r + gamma (1 - terminated)
  min_k Q'_k(s', clip(pi'(s') + clip(0.2 eps, -0.5, 0.5), -1, 1))``;
* actor: ``mean_b(-lambda Q_1(s, pi(s)) + mean((pi(s) - a)^2))``, ``lambda = alpha / mean|Q_1|``
  with the critic's parameters detached.

``reduction="none"`` returns both losses per sample (``[B]``), each sample's actor loss with its
own BC term, as :class:`~srtd_torchrl.objectives.PerSampleTD3BCLoss` does for TorchRL's loss
(PCGrad averages them per task); :meth:`actor_terms` gives the per-sample ``Q_1`` and BC terms.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from srtd_torchrl.modules import EnsembleMLP, make_deterministic_actor
    >>> actor = make_deterministic_actor(observation_dim=3, context_dim=2, action_dim=2, hidden=(8,))
    >>> critics = EnsembleMLP(members=2, in_features=3 + 2 + 2, out_features=1, hidden=(8,))
    >>> loss = FusedTD3BCLoss(actor_network=actor, qvalue_network=critics)
    >>> n = 4
    >>> td = TensorDict({"observation": torch.randn(n, 3), "task_context": torch.zeros(n, 2),
    ...     "action": torch.zeros(n, 2), "next": {"observation": torch.randn(n, 3),
    ...     "task_context": torch.zeros(n, 2), "reward": torch.ones(n, 1),
    ...     "terminated": torch.zeros(n, 1, dtype=torch.bool)}}, [n])
    >>> sorted(loss(td).keys())
    ['bc_loss', 'lmbd', 'loss_actor', 'loss_qvalue']
"""

from __future__ import annotations

import copy
from typing import Annotated

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn

from srtd_torchrl.modules.body_ensemble import BodyEnsemble
from srtd_torchrl.modules.ensemble import EnsembleMLP
from srtd_torchrl.objectives.ensemble_critic import EnsembleCriticLoss
from srtd_torchrl.objectives.td3bc_lambda import TD3BC_ALPHA, td3bc_lambda
from srtd_torchrl.settings import Fraction, NonNegative, OneOf, checked

REDUCTIONS = ("mean", "none")


@checked
class FusedTD3BCLoss(EnsembleCriticLoss):
    """TD3+BC over ``observation ++ task_context`` with an ensemble critic.

    Args:
        actor_network: the deterministic actor (``in_keys`` observation and task context,
            ``out_keys`` ``["action"]``); called on its module directly.
        qvalue_network: the critics over ``obs ++ context ++ action``: ``EnsembleMLP(members=2, ...)``, or
            a ``BodyEnsemble`` of another body (``make_ensemble_qvalue`` builds either). Both networks
            may be given by position, as to TorchRL's ``TD3BCLoss(actor, critic)``.

    Keyword Args:
        bounds: action bounds for the target policy's smoothed action.
        alpha: TD3+BC's behaviour-cloning trade-off (Table 1: 2.5).
        policy_noise: target policy smoothing noise std (0.2).
        noise_clip: clip of that noise (0.5).
        gamma: discount.
        precision: ``"fp32"`` or ``"bf16"`` (networks under autocast, losses in float32).
        reduction: ``"mean"`` (scalar losses) or ``"none"`` (per-sample losses).
    """

    out_keys = ["loss_actor", "loss_qvalue", "bc_loss", "lmbd"]

    def __init__(
        self, actor_network: TensorDictModule, qvalue_network: EnsembleMLP | BodyEnsemble, *,
        bounds: tuple[float, float] = (-1.0, 1.0), alpha: NonNegative = TD3BC_ALPHA, policy_noise: NonNegative = 0.2,
        noise_clip: NonNegative = 0.5, gamma: Fraction = 0.99, precision: str = "fp32",
        reduction: Annotated[str, OneOf(REDUCTIONS)] = "mean",
    ) -> None:
        super().__init__(actor_network, precision=precision)
        self.reduction = reduction
        self.actor_network = actor_network
        self.qvalue_network = qvalue_network
        self.target_actor_network = copy.deepcopy(actor_network).requires_grad_(False)
        self.target_qvalue_network = copy.deepcopy(qvalue_network).requires_grad_(False)
        self.min_action, self.max_action = float(bounds[0]), float(bounds[1])
        self.alpha, self.policy_noise, self.noise_clip, self.gamma = alpha, policy_noise, noise_clip, gamma

    @torch.compiler.disable
    def _smoothing_noise(self, action: torch.Tensor) -> torch.Tensor:
        """Target policy smoothing noise, drawn eagerly so that a compiled loss keeps the eager random stream."""
        return (torch.randn_like(action) * self.policy_noise).clamp(-self.noise_clip, self.noise_clip)

    def qvalue_loss(self, td: TensorDictBase) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The critics' loss (sum over critics of the squared TD error, averaged over the batch) and detached values."""
        keys = self.tensor_keys
        action = td.get(keys.action)
        noise = self._smoothing_noise(action)
        with torch.no_grad():
            next_observation, next_context = self._state(td, "next")
            with self._autocast():
                next_action = self.target_actor_network.module(next_observation, next_context)
            next_action = (next_action.float() + noise).clamp(self.min_action, self.max_action)
            with self._autocast():
                next_q = self.target_qvalue_network(next_observation, next_context, next_action)
            next_value = next_q.float().amin(0)
            not_terminated = (~td.get(("next", keys.terminated))).float()
            target = td.get(("next", keys.reward)) + self.gamma * not_terminated * next_value
        with self._autocast():
            q = self.qvalue_network(*self._state(td), action)
        q = q.float()
        loss = self._reduce((q - target).pow(2).sum(0).squeeze(-1))
        return loss, {"pred_value": q.detach().squeeze(-1), "target_value": target.squeeze(-1)}

    def actor_terms(self, td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-sample ``Q_1(s, pi(s))`` (critic parameters detached) and BC term ``mean_j (pi(s)_j - a_j)^2``."""
        q, squared_error = self._actor_outputs(td)
        return q, squared_error.mean(-1)

    def actor_loss(self, td: TensorDictBase) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """``-lambda Q_1(s, pi(s)) + BC`` (critic parameters detached) and its parts."""
        q, squared_error = self._actor_outputs(td)
        lmbd = td3bc_lambda(q, alpha=self.alpha)
        if self.reduction == "none":
            return -lmbd * q + squared_error.mean(-1), {"bc_loss": squared_error.mean().detach(), "lmbd": lmbd}
        bc_loss = squared_error.mean()
        return (-lmbd * q + bc_loss).mean(), {"bc_loss": bc_loss.detach(), "lmbd": lmbd}

    def _actor_outputs(self, td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        observation, context = self._state(td)
        with self._autocast():
            action = self.actor_network.module(observation, context)
            q = self.qvalue_network(observation, context, action, members=1, detach=True)
        return q.float()[0].squeeze(-1), (action.float() - td.get(self.tensor_keys.action)).pow(2)

    def _reduce(self, per_sample: torch.Tensor) -> torch.Tensor:
        return per_sample.mean() if self.reduction == "mean" else per_sample

    def forward(self, td: TensorDictBase) -> TensorDict:
        loss_qvalue, _ = self.qvalue_loss(td)
        loss_actor, meta = self.actor_loss(td)
        return TensorDict({"loss_actor": loss_actor, "loss_qvalue": loss_qvalue, **meta}, batch_size=[])

    def target_pairs(self) -> list[tuple[nn.Module, nn.Module]]:
        """The actor's target beside the critics'."""
        return [(self.target_actor_network, self.actor_network), *super().target_pairs()]
