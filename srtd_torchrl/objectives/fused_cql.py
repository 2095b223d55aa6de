"""CQL(H)'s loss with fused twin critics: every Q-value of an update in one batched pass.

A CQL update scores each state under ``1 + 3N`` actions (its dataset action, ``N`` uniform
ones, ``N`` from ``pi(.|s)`` and ``N`` from ``pi(.|s')``) with both critics. Here the critics
are one :class:`~srtd_torchrl.modules.EnsembleMLP`, and all ``2 x B x (1 + 3N)`` values come from
batched calls: a ``baddbmm`` per layer (a :class:`~srtd_torchrl.modules.BodyEnsemble` vmaps any
other body, such as Soft Modularization's, the same way). The policy is evaluated once per state and sampled
``N`` times, instead of being re-run on ``N`` repeated copies of each state.

The loss is the CQL(H) of Kumar et al. (2020) and of the authors' reference code:

* TD: ``sum_k mean_b (Q_k(s, a) - y)^2``, ``y = r + gamma (1 - terminated) min_k Q'_k(s', a')``,
  ``a' ~ pi(.|s')`` (minus ``alpha log pi(a'|s')`` unless ``deterministic_backup``);
* conservative term, per critic and state, a log-sum-exp over the ``3N`` importance-weighted
  sampled actions: ``w T logsumexp_j((Q_k(s, a_j) - log p(a_j)) / T) - w Q_k(s, a)``, where
  ``p`` is the uniform density ``2^-A`` or the (detached) policy density, summed over critics
  and averaged over states; with ``with_lagrange`` it is scaled by ``alpha'``, which is tuned
  so that the gap stays near ``lagrange_thresh``;
* actor: ``mean_b(alpha log pi(a~|s) - min_k Q_k(s, a~))`` with the critics detached;
* temperature: ``-log_alpha (log pi + target_entropy)``, ``target_entropy = -A`` by default.

TorchRL's ``CQLLoss`` (``method=cql_torchrl``) gives the same TD, actor and temperature losses
(``tests/objectives/test_fused_cql.py`` checks them). Its conservative term differs from the
reference in two ways: its log-sum-exp runs over the three kinds of action of each sample, not
over all ``3N`` actions of a state, and it scores the ``pi(.|s')`` actions at ``s'``, not at ``s``.

Random draws, in order (a run is reproducible from the seed): the TD target's ``a'``; the
``[B, N, A]`` uniform actions; ``N`` samples of ``pi(.|s)``; ``N`` of ``pi(.|s')``; the actor's
``a~``.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from srtd_torchrl.modules import EnsembleMLP, make_tanh_gaussian_actor
    >>> actor = make_tanh_gaussian_actor(observation_dim=3, context_dim=2, action_dim=2, hidden=(8,))
    >>> critics = EnsembleMLP(members=2, in_features=3 + 2 + 2, out_features=1, hidden=(8,))
    >>> loss = FusedCQLLoss(actor_network=actor, qvalue_network=critics, num_random=4)
    >>> n = 5
    >>> td = TensorDict({"observation": torch.randn(n, 3), "task_context": torch.zeros(n, 2),
    ...     "action": torch.zeros(n, 2), "next": {"observation": torch.randn(n, 3),
    ...     "task_context": torch.zeros(n, 2), "reward": torch.ones(n, 1),
    ...     "terminated": torch.zeros(n, 1, dtype=torch.bool)}}, [n])
    >>> sorted(loss(td).keys())
    ['alpha', 'entropy', 'loss_actor', 'loss_alpha', 'loss_cql', 'loss_qvalue']
"""

from __future__ import annotations

import copy
import math
from typing import Annotated

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn
from torchrl.modules import ProbabilisticActor
from torchrl.modules.distributions import TanhNormal
from torchrl.objectives.utils import distance_loss

from srtd_torchrl.modules.body_ensemble import BodyEnsemble
from srtd_torchrl.modules.ensemble import EnsembleMLP
from srtd_torchrl.objectives.ensemble_critic import EnsembleCriticLoss
from srtd_torchrl.settings import Fraction, NonNegative, OneOf, Positive, PositiveInt, checked

ALPHA_PRIME_MAX = 1e6  # clamp of alpha' = exp(log_alpha'), as in the reference code
DISTANCE_LOSSES = ("l2", "l1", "smooth_l1")  # what torchrl.objectives.utils.distance_loss takes


@checked
class FusedCQLLoss(EnsembleCriticLoss):
    """CQL(H) over ``observation ++ task_context`` with a tanh-Gaussian actor and an ensemble critic.

    Args:
        actor_network: the tanh-Gaussian policy (``make_tanh_gaussian_actor``; reads ``observation``
            and ``task_context``).
        qvalue_network: the critics over ``obs ++ context ++ action``: ``EnsembleMLP(members=2, ...)``, or
            a ``BodyEnsemble`` of another body (``make_ensemble_qvalue`` builds either). Both networks
            may be given by position, as to TorchRL's ``CQLLoss(actor, critic)``.

    Keyword Args:
        num_random: ``N``, actions of each kind sampled per state for the conservative term.
        temperature: ``T`` of the log-sum-exp.
        min_q_weight: ``w``, the conservative term's weight.
        alpha_init: initial entropy temperature.
        fixed_alpha: keep the temperature at ``alpha_init`` (no ``loss_alpha``).
        target_entropy: ``"auto"`` (``-action_dim``) or a number.
        with_lagrange: tune ``alpha'`` so that the conservative gap stays near ``lagrange_thresh``.
        lagrange_thresh: that gap.
        deterministic_backup: leave the entropy bonus out of the TD target.
        loss_function: TD error distance, ``"l2"`` (the reference's MSE), ``"l1"`` or ``"smooth_l1"``.
        gamma: discount.
        precision: ``"fp32"`` or ``"bf16"`` (critics under autocast; the policy and losses in float32).
        chunk_rows: about how many ``(s, a)`` rows go through the critics per batched call, or
            ``None`` for all ``B (1 + 3N)`` in one (what a GPU wants). The values do not depend
            on it. On a CPU, critics in row blocks (``EnsembleMLP(row_blocks=True)``, which keep their
            own parts in cache) ran fastest at 4,096 or more, PyTorch's kernels at 1,024
            (``benchmarks/README.md``).
    """

    def __init__(
        self, actor_network: ProbabilisticActor, qvalue_network: EnsembleMLP | BodyEnsemble, *,
        num_random: PositiveInt = 10, temperature: Positive = 1.0, min_q_weight: NonNegative = 1.0,
        alpha_init: Positive = 1.0, fixed_alpha: bool = False, target_entropy: str | float = "auto",
        with_lagrange: bool = False, lagrange_thresh: float = 5.0, deterministic_backup: bool = True,
        loss_function: Annotated[str, OneOf(DISTANCE_LOSSES)] = "l2", gamma: Fraction = 0.99, precision: str = "fp32",
        chunk_rows: PositiveInt | None = 4096,
    ) -> None:
        super().__init__(actor_network, precision=precision)
        self.actor_network = actor_network
        self.qvalue_network = qvalue_network
        self.target_qvalue_network = copy.deepcopy(qvalue_network).requires_grad_(False)
        self.action_dim = int(actor_network.spec["action"].shape[-1])
        self.num_random, self.temperature, self.min_q_weight = num_random, temperature, min_q_weight
        self.fixed_alpha, self.with_lagrange, self.lagrange_thresh = fixed_alpha, with_lagrange, lagrange_thresh
        self.deterministic_backup, self.loss_function, self.gamma = deterministic_backup, loss_function, gamma
        self.chunk_rows = chunk_rows
        self.target_entropy = -float(self.action_dim) if target_entropy == "auto" else float(target_entropy)
        log_alpha = torch.tensor(math.log(alpha_init))
        if fixed_alpha:
            self.register_buffer("log_alpha", log_alpha)
        else:
            self.log_alpha = nn.Parameter(log_alpha)
        if with_lagrange:
            self.log_alpha_prime = nn.Parameter(torch.zeros(()))

    @property
    def out_keys(self) -> list[str]:
        keys = ["loss_actor", "loss_qvalue", "loss_cql", "alpha", "entropy"]
        keys += [] if self.fixed_alpha else ["loss_alpha"]
        return keys + (["loss_alpha_prime"] if self.with_lagrange else [])

    def policy(self, observation: torch.Tensor, context: torch.Tensor) -> TanhNormal:
        """``pi(.|s)`` for a batch of states."""
        inputs = TensorDict(dict(zip(self.actor_network.in_keys, (observation, context), strict=True)),
                            batch_size=observation.shape[:-1])
        return self.actor_network.get_dist(inputs)

    def _sample(self, dist: TanhNormal) -> tuple[torch.Tensor, torch.Tensor]:
        """``N`` detached samples per state, ``[B, N, A]``, and their log-densities ``[B, N]``."""
        action, log_prob = dist.rsample_and_log_prob((self.num_random,))
        return action.detach().transpose(0, 1), log_prob.detach().transpose(0, 1)

    @property
    def alpha(self) -> torch.Tensor:
        """The entropy temperature (detached)."""
        return self.log_alpha.detach().exp()

    def qvalue_loss(self, td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
        """The TD loss, the conservative term and (with ``with_lagrange``) ``loss_alpha_prime``."""
        keys = self.tensor_keys
        observation, context = self._state(td)
        next_observation, next_context = self._state(td, "next")
        action = td.get(keys.action)
        with torch.no_grad():
            next_dist = self.policy(next_observation, next_context)
            next_action, next_log_prob = next_dist.rsample_and_log_prob()
            with self._autocast():
                next_q = self.target_qvalue_network(next_observation, next_context, next_action)
            next_value = next_q.float().amin(0).squeeze(-1)
            if not self.deterministic_backup:
                next_value = next_value - self.alpha * next_log_prob
            not_terminated = (~td.get(("next", keys.terminated))).float().squeeze(-1)
            target = td.get(("next", keys.reward)).squeeze(-1) + self.gamma * not_terminated * next_value
            uniform = torch.empty(*action.shape[:-1], self.num_random, action.shape[-1],
                                  device=action.device).uniform_(-1.0, 1.0)
            current, current_log_prob = self._sample(self.policy(observation, context))
            following, following_log_prob = self._sample(next_dist)
        actions = torch.cat([action.unsqueeze(-2), uniform, current, following], dim=-2)  # [B, 1 + 3N, A]
        q = self._chunked_q(observation, context, actions)  # [2, B, 1 + 3N]
        data_q, sampled_q = q[..., 0], q[..., 1:]
        loss_qvalue = distance_loss(data_q, target.expand_as(data_q), loss_function=self.loss_function).sum(0).mean()

        log_density = torch.cat([uniform.new_full(uniform.shape[:-1], -self.action_dim * math.log(2.0)),
                                 current_log_prob, following_log_prob], dim=-1)
        soft_max = torch.logsumexp((sampled_q - log_density) / self.temperature, dim=-1) * self.temperature
        gap = (soft_max - data_q).mean(-1) * self.min_q_weight  # [2]: per critic, over states
        if not self.with_lagrange:
            return loss_qvalue, gap.sum(), {}
        alpha_prime = self.log_alpha_prime.exp().clamp(0.0, ALPHA_PRIME_MAX)
        loss_cql = (alpha_prime.detach() * (gap - self.lagrange_thresh)).sum()
        loss_alpha_prime = -0.5 * (alpha_prime * (gap.detach() - self.lagrange_thresh)).sum()
        return loss_qvalue, loss_cql, {"loss_alpha_prime": loss_alpha_prime}

    def _chunked_q(self, observation: torch.Tensor, context: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Both critics on every ``(s, a_j)``, ``chunk_rows`` rows of whole states per call."""
        states = actions.shape[0] if self.chunk_rows is None else max(1, self.chunk_rows // actions.shape[-2])
        values = []
        for obs, ctx, act in zip(observation.split(states), context.split(states), actions.split(states), strict=True):
            rows = act.shape[:-1]
            with self._autocast():
                values.append(self.qvalue_network(obs.unsqueeze(-2).expand(*rows, -1),
                                                  ctx.unsqueeze(-2).expand(*rows, -1), act))
        return torch.cat(values, dim=1).float().squeeze(-1)

    def actor_loss(self, td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """``alpha log pi - min_k Q_k`` at a reparameterized ``a~ ~ pi(.|s)``, and ``log pi`` (detached)."""
        observation, context = self._state(td)
        action, log_prob = self.policy(observation, context).rsample_and_log_prob()
        with self._autocast():
            q = self.qvalue_network(observation, context, action, detach=True)
        min_q = q.float().amin(0).squeeze(-1)
        return (self.alpha * log_prob - min_q).mean(), log_prob.detach()

    def alpha_loss(self, log_prob: torch.Tensor) -> torch.Tensor:
        """``-log_alpha (log pi + target_entropy)``, averaged."""
        return -(self.log_alpha * (log_prob + self.target_entropy)).mean()

    def forward(self, td: TensorDictBase) -> TensorDict:
        loss_qvalue, loss_cql, lagrange = self.qvalue_loss(td)
        loss_actor, log_prob = self.actor_loss(td)
        out = {"loss_actor": loss_actor, "loss_qvalue": loss_qvalue, "loss_cql": loss_cql, **lagrange,
               "alpha": self.alpha, "entropy": -log_prob.mean()}
        if not self.fixed_alpha:
            out["loss_alpha"] = self.alpha_loss(log_prob)
        return TensorDict(out, batch_size=[])
