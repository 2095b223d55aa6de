"""TD3+BC on the fused loss (:class:`~srtd_torchrl.objectives.FusedTD3BCLoss`): the fast default.

Same update rule, hyperparameters and networks as :class:`~srtd_torchrl.methods.TD3BC` (the
reference on TorchRL's ``TD3BCLoss``, ``method=td3bc_torchrl``); the twin critics are one
ensemble network, Adam is PyTorch's fused kernel, the critic is detached inside the actor's
loss, a float32 CPU batch's gradients are computed by hand in row blocks
(:class:`~srtd_torchrl.objectives.td3bc_row_blocks.RowBlockTD3BCGradients`), and ``precision="bf16"`` /
``compile=True`` are opt-in speed-ups
(``benchmarks/throughput.py`` measures each).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> method = FusedTD3BC(observation_dim=3, context_dim=2, action_dim=2, hidden=(16,))
    >>> n = 8
    >>> batch = TensorDict({"observation": torch.randn(n, 3), "task_context": torch.zeros(n, 2),
    ...     "action": torch.rand(n, 2) * 2 - 1, "next": {"observation": torch.randn(n, 3),
    ...     "task_context": torch.zeros(n, 2), "reward": torch.randn(n, 1),
    ...     "done": torch.zeros(n, 1, dtype=torch.bool), "terminated": torch.zeros(n, 1, dtype=torch.bool)}}, [n])
    >>> sorted(method.update(batch).keys())
    ['loss_qvalue']
    >>> sorted(method.update(batch).keys())
    ['loss_actor', 'loss_qvalue']
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule

from srtd_torchrl.methods.base import DelayedActorMethod
from srtd_torchrl.modules import ObservationNormalizer
from srtd_torchrl.modules.agents import BodyFactory, make_deterministic_actor, make_ensemble_qvalue
from srtd_torchrl.objectives.ensemble_critic import PRECISIONS
from srtd_torchrl.objectives.fused_td3bc import FusedTD3BCLoss
from srtd_torchrl.objectives.td3bc_row_blocks import RowBlockTD3BCGradients
from srtd_torchrl.settings import Fraction, OneOf, Positive, PositiveFraction, PositiveInt, Widths, checked


@checked
class FusedTD3BC(DelayedActorMethod):
    """TD3+BC: a critic step every update; an actor step and target update every ``policy_delay``.

    Keyword Args:
        observation_dim: size of ``observation``.
        context_dim: size of ``task_context``.
        action_dim: size of ``action``.
        loss: ``(actor_network=, qvalue_network=, gamma=, precision=) -> FusedTD3BCLoss`` (or a subclass).
        hidden: hidden layer sizes of actor and critics (Table 1: 3x256).
        lr: Adam learning rate of both.
        gamma: discount.
        policy_delay: critic steps per actor step.
        tau: Polyak coefficient of the target networks.
        normalizer: observation normalization inside the networks.
        precision: ``"fp32"`` or ``"bf16"`` (autocast networks, float32 losses and weights).
        compile: ``torch.compile`` the two loss computations (a one-off compile of tens of seconds).
        body: the networks' body factory (default: an MLP with ``hidden``, critics as one
            ``EnsembleMLP``); e.g. a partial of :class:`~srtd_torchrl.modules.SoftModularBody`,
            whose twin critics are then one vmapped ``BodyEnsemble``.
        row_blocks: run the default MLP networks' float32 CPU batches of 512 rows per thread or more on
            numpy's one-thread BLAS, in row blocks (:mod:`srtd_torchrl.modules.row_threads`; another ``body``
            runs on PyTorch's kernels). Changes the rounding, not the math.
        hand_gradients: with ``row_blocks`` and the default loss, compute both steps' gradients by hand in the
            row blocks where a batch allows it (:mod:`srtd_torchrl.objectives.td3bc_row_blocks`: two pool runs
            per update instead of six, no autograd graph); autograd otherwise. Changes the rounding, not the
            math.
    """

    def __init__(
        self,
        *,
        observation_dim: int,
        context_dim: int,
        action_dim: int,
        loss: Callable[..., FusedTD3BCLoss] = FusedTD3BCLoss,
        hidden: Widths = (256, 256, 256),
        lr: Positive = 1e-4,
        gamma: Fraction = 0.99,
        policy_delay: PositiveInt = 2,
        tau: PositiveFraction = 0.005,
        normalizer: ObservationNormalizer | None = None,
        precision: Annotated[str, OneOf(tuple(PRECISIONS))] = "fp32",
        compile: bool = False,
        body: BodyFactory | None = None,
        row_blocks: bool = True,
        hand_gradients: bool = True,
    ) -> None:
        super().__init__()
        sizes = dict(observation_dim=observation_dim, context_dim=context_dim, action_dim=action_dim,
                     hidden=tuple(hidden), normalizer=normalizer, body=body, row_blocks=row_blocks)
        self.actor = make_deterministic_actor(**sizes)
        critics = make_ensemble_qvalue(**sizes)
        self.loss_module = loss(actor_network=self.actor, qvalue_network=critics, gamma=gamma, precision=precision)
        self.policy_delay, self.tau = policy_delay, tau
        self.optimizers = {
            "actor": torch.optim.Adam(self.actor.parameters(), lr=lr, fused=True),
            "critic": torch.optim.Adam(critics.parameters(), lr=lr, fused=True),
        }
        self._qvalue_loss = torch.compile(self.loss_module.qvalue_loss) if compile else self.loss_module.qvalue_loss
        self._actor_loss = torch.compile(self.loss_module.actor_loss) if compile else self.loss_module.actor_loss
        self._hand_gradients = (RowBlockTD3BCGradients(self.loss_module)
                                if hand_gradients and row_blocks and not compile else None)
        self._by_hand = False  # whether this update's steps take the by-hand gradients (set by _update)

    def _update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        # decided once per update: both steps read the same batch
        self._by_hand = self._hand_gradients is not None and self._hand_gradients.applies(batch)
        return super()._update(batch)

    def _critic_step(self, batch: TensorDictBase) -> torch.Tensor:
        if not self._by_hand:
            return super()._critic_step(batch)
        return self._stepped("critic", self._hand_gradients.qvalue(batch))

    def _actor_step(self, batch: TensorDictBase) -> torch.Tensor:
        if not self._by_hand:
            return super()._actor_step(batch)
        return self._stepped("actor", self._hand_gradients.actor(batch))

    def _stepped(self, optimizer: str, loss: torch.Tensor) -> torch.Tensor:
        """``loss`` after a step of ``optimizer`` on the gradients the by-hand step set."""
        self.optimizers[optimizer].step()
        return loss

    @property
    def policy(self) -> TensorDictModule:
        return self.actor

    def _update_targets(self) -> None:
        self.loss_module.update_targets(self.tau)
