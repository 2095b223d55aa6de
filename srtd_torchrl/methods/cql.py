"""CQL (Kumar et al. 2020) on ``observation ++ task_context``, with TorchRL's ``CQLLoss``.

The loop over TorchRL's own loss (``method=cql_torchrl``): the reference the fused default
(:class:`~srtd_torchrl.methods.FusedCQL`, ``method=cql``) is measured against; with
``body=`` it runs other networks, such as Soft-Mod's, on TorchRL's loss.

A tanh-Gaussian actor and twin critics (3x256, each He-initialized on its own:
:func:`~srtd_torchrl.objectives.reinitialize_critic_copies`); the entropy temperature alpha is
learned unless ``fixed_alpha``; ``with_lagrange`` turns on the Lagrange variant that tunes the
conservative weight to keep the CQL gap near ``lagrange_thresh``. As in TorchRL's offline CQL
example, one Adam step on the sum of the actor, critic (+ CQL), alpha and alpha' losses (the
loss detaches what each term must not move).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> method = CQL(observation_dim=3, context_dim=2, action_dim=2, hidden=(16,), loss=partial(CQLLoss, num_random=2))
    >>> n = 8
    >>> batch = TensorDict({"observation": torch.randn(n, 3), "task_context": torch.zeros(n, 2),
    ...     "action": torch.rand(n, 2) * 2 - 1, "next": {"observation": torch.randn(n, 3),
    ...     "task_context": torch.zeros(n, 2), "reward": torch.randn(n, 1),
    ...     "done": torch.zeros(n, 1, dtype=torch.bool), "terminated": torch.zeros(n, 1, dtype=torch.bool)}}, [n])
    >>> sorted(k for k in method.update(batch).keys() if k.startswith("loss"))
    ['loss_actor', 'loss_actor_bc', 'loss_alpha', 'loss_cql', 'loss_qvalue']
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from functools import partial

import torch
from tensordict import TensorDictBase
from torchrl.modules import ProbabilisticActor
from torchrl.objectives import CQLLoss, LossModule, SoftUpdate

from srtd_torchrl.methods.base import OfflineMethod, step, trainable
from srtd_torchrl.modules import ObservationNormalizer
from srtd_torchrl.modules.agents import BodyFactory, make_qvalue, make_tanh_gaussian_actor
from srtd_torchrl.objectives.critic_copies import reinitialize_critic_copies
from srtd_torchrl.settings import Fraction, Positive, PositiveFraction, Widths, checked

DEFAULT_CQL_LOSS = partial(CQLLoss, loss_function="l2", num_random=10, temperature=1.0, min_q_weight=1.0,
                           with_lagrange=False, lagrange_thresh=5.0, deterministic_backup=True, max_q_backup=False)


OPTIMIZED_LOSSES = ("loss_actor", "loss_qvalue", "loss_cql", "loss_alpha", "loss_alpha_prime")


def cql_optimizer(loss: LossModule, *, actor: Iterable[torch.Tensor], critics: Iterable[torch.Tensor],
                  actor_lr: float, critic_lr: float, fused: bool = False) -> torch.optim.Adam:
    """One Adam over everything a CQL step on :data:`OPTIMIZED_LOSSES` moves.

    Groups: the actor and the temperature ``log_alpha`` (unless ``loss.fixed_alpha``) at
    ``actor_lr``, the critics and ``log_alpha_prime`` (when ``loss.with_lagrange``) at ``critic_lr``.
    """
    groups = [{"params": list(actor), "lr": actor_lr}, {"params": list(critics), "lr": critic_lr}]
    if not getattr(loss, "fixed_alpha", False):
        groups.append({"params": [loss.log_alpha], "lr": actor_lr})
    if getattr(loss, "with_lagrange", False):
        groups.append({"params": [loss.log_alpha_prime], "lr": critic_lr})
    return torch.optim.Adam(groups, fused=fused)


@checked
class CQL(OfflineMethod):
    """CQL with learned temperature; fixed-alpha and Lagrange variants through ``loss``.

    Keyword Args:
        observation_dim: size of ``observation``.
        context_dim: size of ``task_context``.
        action_dim: size of ``action``.
        loss: ``(actor_network=..., qvalue_network=..., action_spec=...) -> LossModule``; ``CQLLoss``
            by default (``fixed_alpha=True`` or ``with_lagrange=True`` select the variants).
        hidden: hidden layer sizes.
        actor_lr: Adam learning rate of the actor (and alpha).
        critic_lr: Adam learning rate of the critics (and alpha').
        gamma: discount.
        tau: Polyak coefficient of the target critics.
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
        loss: Callable[..., LossModule] = DEFAULT_CQL_LOSS,
        hidden: Widths = (256, 256, 256),
        actor_lr: Positive = 1e-4,
        critic_lr: Positive = 1e-4,
        gamma: Fraction = 0.99,
        tau: PositiveFraction = 0.005,
        normalizer: ObservationNormalizer | None = None,
        body: BodyFactory | None = None,
    ) -> None:
        super().__init__()
        sizes = dict(observation_dim=observation_dim, context_dim=context_dim, action_dim=action_dim,
                     hidden=tuple(hidden), normalizer=normalizer, body=body)
        self.actor = make_tanh_gaussian_actor(**sizes)
        critic = partial(make_qvalue, **sizes)
        self.loss_module = loss(actor_network=self.actor, qvalue_network=critic(), action_spec=self.actor.spec)
        reinitialize_critic_copies(self.loss_module, critic)  # He init, not TorchRL's uniform re-draw
        self.loss_module.make_value_estimator(gamma=gamma)
        self.target_updater = SoftUpdate(self.loss_module, tau=tau)
        module = self.loss_module
        self.optimizers = {"all": cql_optimizer(module, actor=trainable(module.actor_network_params.values(True, True)),
                                                critics=trainable(module.qvalue_network_params.values(True, True)),
                                                actor_lr=actor_lr, critic_lr=critic_lr)}

    @property
    def policy(self) -> ProbabilisticActor:
        return self.actor

    def _update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        out = self.loss_module(batch)
        trained = [k for k in OPTIMIZED_LOSSES if k in out.keys()]
        step(self.optimizers["all"], sum(out.get(k) for k in trained))
        self.target_updater.step()
        # loss_actor_bc (the BC warm-start term of TorchRL's example) is reported, not optimized.
        return {k: out.get(k) for k in out.keys() if k.startswith("loss_") or k == "alpha"}
