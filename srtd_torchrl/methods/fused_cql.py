"""CQL on the fused loss (:class:`~srtd_torchrl.objectives.FusedCQLLoss`): the fast default.

Same networks, hyperparameters and update rule as :class:`~srtd_torchrl.methods.CQL` (the loop
over TorchRL's ``CQLLoss``, ``method=cql_torchrl``): a tanh-Gaussian actor, twin critics (here
one ensemble network), a learned temperature, and one Adam step (PyTorch's fused kernel) on the
sum of the losses, each of which detaches what it must not move. The conservative term is the
reference CQL(H) one (see the loss for how TorchRL's differs).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> method = FusedCQL(observation_dim=3, context_dim=2, action_dim=2, hidden=(16,))
    >>> n = 8
    >>> batch = TensorDict({"observation": torch.randn(n, 3), "task_context": torch.zeros(n, 2),
    ...     "action": torch.rand(n, 2) * 2 - 1, "next": {"observation": torch.randn(n, 3),
    ...     "task_context": torch.zeros(n, 2), "reward": torch.randn(n, 1),
    ...     "done": torch.zeros(n, 1, dtype=torch.bool), "terminated": torch.zeros(n, 1, dtype=torch.bool)}}, [n])
    >>> sorted(k for k in method.update(batch).keys() if k.startswith("loss"))
    ['loss_actor', 'loss_alpha', 'loss_cql', 'loss_qvalue']
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

import torch
from tensordict import TensorDictBase
from torchrl.modules import ProbabilisticActor

from srtd_torchrl.methods.base import OfflineMethod, step
from srtd_torchrl.methods.cql import OPTIMIZED_LOSSES, cql_optimizer
from srtd_torchrl.modules import ObservationNormalizer
from srtd_torchrl.modules.agents import BodyFactory, make_ensemble_qvalue, make_tanh_gaussian_actor
from srtd_torchrl.objectives.ensemble_critic import PRECISIONS
from srtd_torchrl.objectives.fused_cql import FusedCQLLoss
from srtd_torchrl.settings import Fraction, OneOf, Positive, PositiveFraction, Widths, checked


@checked
class FusedCQL(OfflineMethod):
    """CQL with a learned temperature; fixed-alpha and Lagrange variants through ``loss``.

    Keyword Args:
        observation_dim: size of ``observation``.
        context_dim: size of ``task_context``.
        action_dim: size of ``action``.
        loss: ``(actor_network=, qvalue_network=, gamma=, precision=) -> FusedCQLLoss`` (or a subclass);
            ``fixed_alpha=True`` or ``with_lagrange=True`` select the variants.
        hidden: hidden layer sizes of actor and critics.
        actor_lr: Adam learning rate of the actor (and alpha).
        critic_lr: Adam learning rate of the critics (and alpha').
        gamma: discount.
        tau: Polyak coefficient of the target critics.
        normalizer: observation normalization inside the networks.
        precision: ``"fp32"`` or ``"bf16"`` (critics under autocast, float32 losses and weights).
        body: the networks' body factory (default: an MLP with ``hidden``, critics as one
            ``EnsembleMLP``); e.g. a partial of :class:`~srtd_torchrl.modules.SoftModularBody`
            for Soft Modularization, whose twin critics are then one vmapped ``BodyEnsemble``.
        row_blocks: the default MLP networks in row blocks on numpy's BLAS, as in
            :class:`~srtd_torchrl.methods.FusedTD3BC`.
    """

    def __init__(
        self,
        *,
        observation_dim: int,
        context_dim: int,
        action_dim: int,
        loss: Callable[..., FusedCQLLoss] = FusedCQLLoss,
        hidden: Widths = (256, 256, 256),
        actor_lr: Positive = 1e-4,
        critic_lr: Positive = 1e-4,
        gamma: Fraction = 0.99,
        tau: PositiveFraction = 0.005,
        normalizer: ObservationNormalizer | None = None,
        precision: Annotated[str, OneOf(tuple(PRECISIONS))] = "fp32",
        body: BodyFactory | None = None,
        row_blocks: bool = True,
    ) -> None:
        super().__init__()
        sizes = dict(observation_dim=observation_dim, context_dim=context_dim, action_dim=action_dim,
                     hidden=tuple(hidden), normalizer=normalizer, body=body, row_blocks=row_blocks)
        self.actor = make_tanh_gaussian_actor(**sizes)
        critics = make_ensemble_qvalue(**sizes)
        self.loss_module = loss(actor_network=self.actor, qvalue_network=critics, gamma=gamma, precision=precision)
        self.tau = tau
        self.optimizers = {"all": cql_optimizer(self.loss_module, actor=self.actor.parameters(),
                                                critics=critics.parameters(), actor_lr=actor_lr,
                                                critic_lr=critic_lr, fused=True)}

    @property
    def policy(self) -> ProbabilisticActor:
        return self.actor

    def _update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        out = self.loss_module(batch)
        step(self.optimizers["all"], sum(out.get(k) for k in OPTIMIZED_LOSSES if k in out.keys()))
        self.loss_module.update_targets(self.tau)
        return {k: out.get(k) for k in out.keys() if k.startswith("loss_") or k == "alpha"}
