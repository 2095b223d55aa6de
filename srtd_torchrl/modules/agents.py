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
from functools import partial

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import ProbabilisticActor, TanhNormal

from srtd_torchrl.data.format import TASK_CONTEXT
from srtd_torchrl.modules.body_ensemble import BodyEnsemble
from srtd_torchrl.modules.ensemble import EnsembleMLP
from srtd_torchrl.modules.mlp import BodyFactory, mlp_body
from srtd_torchrl.modules.normalization import ObservationNormalizer


def _action_spec(action_dim: int) -> Bounded:
    return Bounded(low=-1.0, high=1.0, shape=(action_dim,))


def _body(body: BodyFactory | None, hidden: Sequence[int], row_blocks: bool) -> BodyFactory:
    """``body``, or the default MLP body (in row blocks with ``row_blocks``; another body runs as it is)."""
    return body if body is not None else partial(mlp_body, hidden=tuple(hidden), row_blocks=row_blocks)


class TanhOutput(nn.Module):
    """``tanh(body(*inputs))``: a deterministic actor's action in ``[-1, 1]``."""

    def __init__(self, body: nn.Module) -> None:
        super().__init__()
        self.body = body

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.body(*inputs))


def make_deterministic_actor(
    *, observation_dim: int, context_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256, 256),
    normalizer: ObservationNormalizer | None = None, body: BodyFactory | None = None, row_blocks: bool = False,
) -> TensorDictModule:
    """``action = tanh(body(observation, task_context))`` (TD3+BC's actor; a 3x256 MLP in appendix Table 1).

    ``row_blocks``: the default MLP body runs training batches on numpy's one-thread BLAS in row blocks
    (:func:`~srtd_torchrl.modules.row_threads.mlp_over_row_blocks`), as in :func:`make_ensemble_qvalue`
    and :func:`make_tanh_gaussian_actor`.
    """
    net = _body(body, hidden, row_blocks)(input_dim=observation_dim, context_dim=context_dim,
                                          output_dim=action_dim, normalizer=normalizer)
    return TensorDictModule(TanhOutput(net), in_keys=["observation", TASK_CONTEXT], out_keys=["action"])


def make_qvalue(
    *, observation_dim: int, context_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256, 256),
    normalizer: ObservationNormalizer | None = None, body: BodyFactory | None = None,
) -> TensorDictModule:
    """``state_action_value = body(observation, task_context, action)``."""
    net = _body(body, hidden, row_blocks=False)(input_dim=observation_dim + action_dim, context_dim=context_dim,
                                                output_dim=1, normalizer=normalizer)
    return TensorDictModule(net, in_keys=["observation", TASK_CONTEXT, "action"], out_keys=["state_action_value"])


def make_ensemble_qvalue(
    *, observation_dim: int, context_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256, 256),
    normalizer: ObservationNormalizer | None = None, body: BodyFactory | None = None, members: int = 2,
    row_blocks: bool = False,
) -> EnsembleMLP | BodyEnsemble:
    """``members`` critics ``body(observation, task_context, action)`` as one network, ``[members, *batch, 1]``.

    An :class:`~srtd_torchrl.modules.EnsembleMLP` (hand-batched) for the default MLP body, a
    :class:`~srtd_torchrl.modules.BodyEnsemble` (vmapped) for any other ``body``.
    """
    if body is None:
        return EnsembleMLP(members=members, in_features=observation_dim + context_dim + action_dim, out_features=1,
                           hidden=tuple(hidden), normalizer=normalizer, row_blocks=row_blocks)
    return BodyEnsemble(body=body, members=members, input_dim=observation_dim + action_dim, context_dim=context_dim,
                        output_dim=1, normalizer=normalizer)


def make_tanh_gaussian_actor(
    *, observation_dim: int, context_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256, 256),
    normalizer: ObservationNormalizer | None = None, body: BodyFactory | None = None, row_blocks: bool = False,
) -> ProbabilisticActor:
    """A tanh-squashed Gaussian policy (CQL's actor): the body gives loc and a softplus scale."""
    net = _body(body, hidden, row_blocks)(input_dim=observation_dim, context_dim=context_dim,
                                          output_dim=2 * action_dim, normalizer=normalizer)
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
