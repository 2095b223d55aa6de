"""TD3+BC (Fujimoto and Gu 2021) on ``observation ++ task_context``, with TorchRL's ``TD3BCLoss``.

Defaults are appendix Table 1: 3x256 ReLU actor and twin critics, He init, Adam lr 1e-4,
alpha 2.5, gamma 0.99, target noise 0.2 clipped at 0.5, policy delay 2, Polyak 0.005; MSE
critic loss, as the TD3_BC code the paper adopts. Each critic copy the loss keeps is
He-initialized on its own (:func:`~srtd_torchrl.objectives.reinitialize_critic_copies`).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> method = TD3BC(observation_dim=3, context_dim=2, action_dim=2, hidden=(16,))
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
from functools import partial

import torch
from tensordict.nn import TensorDictModule
from torchrl.objectives import LossModule, SoftUpdate, TD3BCLoss

from srtd_torchrl.methods.base import DelayedActorMethod, trainable
from srtd_torchrl.modules import ObservationNormalizer
from srtd_torchrl.modules.agents import BodyFactory, make_deterministic_actor, make_qvalue
from srtd_torchrl.objectives.critic_copies import reinitialize_critic_copies
from srtd_torchrl.objectives.td3bc_lambda import TD3BC_ALPHA
from srtd_torchrl.settings import Fraction, Positive, PositiveFraction, PositiveInt, Widths, checked

DEFAULT_TD3BC_LOSS = partial(TD3BCLoss, bounds=(-1.0, 1.0), alpha=TD3BC_ALPHA, policy_noise=0.2, noise_clip=0.5,
                             loss_function="l2")


@checked
class TD3BC(DelayedActorMethod):
    """TD3+BC: a critic step every update, an actor step and target update every ``policy_delay``.

    Keyword Args:
        observation_dim: size of ``observation``.
        context_dim: size of ``task_context``.
        action_dim: size of ``action``.
        loss: ``(actor_network=..., qvalue_network=...) -> LossModule``; TorchRL's ``TD3BCLoss`` by
            default. Any loss with ``actor_loss`` and ``qvalue_loss`` like it works.
        hidden: hidden layer sizes of actor and critics.
        lr: Adam learning rate of both.
        gamma: discount.
        policy_delay: critic steps per actor step.
        tau: Polyak coefficient of the target networks.
        normalizer: observation normalization inside the networks.
        body: the networks' body factory (default: an MLP with ``hidden``); e.g. a partial of
            :class:`~srtd_torchrl.modules.SoftModularBody` for Soft Modularization.
    """

    def __init__(
        self,
        *,
        observation_dim: int,
        context_dim: int,
        action_dim: int,
        loss: Callable[..., LossModule] = DEFAULT_TD3BC_LOSS,
        hidden: Widths = (256, 256, 256),
        lr: Positive = 1e-4,
        gamma: Fraction = 0.99,
        policy_delay: PositiveInt = 2,
        tau: PositiveFraction = 0.005,
        normalizer: ObservationNormalizer | None = None,
        body: BodyFactory | None = None,
    ) -> None:
        super().__init__()
        sizes = dict(observation_dim=observation_dim, context_dim=context_dim, action_dim=action_dim,
                     hidden=tuple(hidden), normalizer=normalizer, body=body)
        self.actor = make_deterministic_actor(**sizes)
        critic = partial(make_qvalue, **sizes)
        self.loss_module = loss(actor_network=self.actor, qvalue_network=critic())
        reinitialize_critic_copies(self.loss_module, critic)  # He init, not TorchRL's uniform re-draw
        self.loss_module.make_value_estimator(gamma=gamma)
        self.target_updater = SoftUpdate(self.loss_module, tau=tau)
        self.policy_delay = policy_delay
        self._qvalue_loss, self._actor_loss = self.loss_module.qvalue_loss, self.loss_module.actor_loss
        self.optimizers = {
            "actor": torch.optim.Adam(trainable(self.loss_module.actor_network_params.values(True, True)), lr=lr),
            "critic": torch.optim.Adam(trainable(self.loss_module.qvalue_network_params.values(True, True)), lr=lr),
        }

    @property
    def policy(self) -> TensorDictModule:
        return self.actor

    def _update_targets(self) -> None:
        self.target_updater.step()
