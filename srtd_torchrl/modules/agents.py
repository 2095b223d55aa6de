"""Actors and critics over ``observation ++ task_context``.

``task_context`` is what tells the agent the task: ``one_hot(task_id)`` for the one-hot
baselines, the task embedding ``z = q_theta(tau)`` for the embedding methods. Both are
computed before the networks see the batch, for ``t`` and (under ``"next"``) for ``t + 1``.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> actor = make_deterministic_actor(observation_dim=3, context_dim=2, action_dim=4, hidden=(8,))
    >>> qvalue = make_qvalue(observation_dim=3, context_dim=2, action_dim=4, hidden=(8,))
    >>> td = TensorDict({"observation": torch.zeros(5, 3), TASK_CONTEXT: torch.zeros(5, 2)}, [5])
    >>> qvalue(actor(td))["state_action_value"].shape
    torch.Size([5, 1])
"""

from __future__ import annotations

from collections.abc import Sequence

from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torchrl.data import Bounded
from torchrl.modules import ProbabilisticActor, TanhNormal

from srtd_torchrl.modules.mlp import ConcatMLP, ObservationNormalizer, make_mlp

TASK_CONTEXT = "task_context"


def _action_spec(action_dim: int) -> Bounded:
    return Bounded(low=-1.0, high=1.0, shape=(action_dim,))


def make_deterministic_actor(
    *, observation_dim: int, context_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256, 256),
    normalizer: ObservationNormalizer | None = None,
) -> TensorDictModule:
    """``action = tanh(MLP(observation ++ task_context))`` (TD3+BC's actor; 3x256 in appendix Table 1)."""
    mlp = make_mlp(observation_dim + context_dim, action_dim, hidden=hidden)
    net = ConcatMLP(mlp, normalizer=normalizer, squash=True)
    return TensorDictModule(net, in_keys=["observation", TASK_CONTEXT], out_keys=["action"])


def make_qvalue(
    *, observation_dim: int, context_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256, 256),
    normalizer: ObservationNormalizer | None = None,
) -> TensorDictModule:
    """``state_action_value = MLP(observation ++ task_context ++ action)``."""
    net = ConcatMLP(make_mlp(observation_dim + context_dim + action_dim, 1, hidden=hidden), normalizer=normalizer)
    return TensorDictModule(net, in_keys=["observation", TASK_CONTEXT, "action"], out_keys=["state_action_value"])


def make_tanh_gaussian_actor(
    *, observation_dim: int, context_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256, 256),
    normalizer: ObservationNormalizer | None = None,
) -> ProbabilisticActor:
    """A tanh-squashed Gaussian policy (CQL's actor): the MLP gives loc and a softplus scale."""
    net = ConcatMLP(make_mlp(observation_dim + context_dim, 2 * action_dim, hidden=hidden), normalizer=normalizer)
    params = TensorDictSequential(
        TensorDictModule(net, in_keys=["observation", TASK_CONTEXT], out_keys=["policy_params"]),
        TensorDictModule(NormalParamExtractor(scale_mapping="biased_softplus_1.0"), in_keys=["policy_params"],
                         out_keys=["loc", "scale"]),
    )
    return ProbabilisticActor(
        module=params, in_keys=["loc", "scale"], spec=_action_spec(action_dim),
        distribution_class=TanhNormal, distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=False, default_interaction_type="deterministic",
    )
