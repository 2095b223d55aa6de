"""What the fused losses share: transition-batch keys, the ensemble critic and the precision.

A subclass reads ``observation`` / ``task_context`` (now and under ``"next"``), ``action`` and
``("next", reward | terminated)`` through :meth:`set_keys`; the state's two keys default to the
actor's own ``in_keys``, as TorchRL's losses take theirs from their networks. It keeps its critics in
``self.qvalue_network`` (an :class:`~srtd_torchrl.modules.EnsembleMLP`, or a
:class:`~srtd_torchrl.modules.BodyEnsemble` for any other body) and runs them under
:meth:`_autocast`, which is bfloat16 autocast when ``precision="bf16"`` and a no-op for fp32.

Example:
    >>> from srtd_torchrl.objectives import FusedTD3BCLoss
    >>> issubclass(FusedTD3BCLoss, EnsembleCriticLoss)
    True
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Annotated

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torch import nn

from srtd_torchrl.modules.body_ensemble import BodyEnsemble
from srtd_torchrl.modules.ensemble import EnsembleMLP
from srtd_torchrl.objectives.keyed import KeyedLoss
from srtd_torchrl.settings import OneOf, checked

PRECISIONS = {"fp32": None, "bf16": torch.bfloat16}


@checked
class EnsembleCriticLoss(KeyedLoss):
    """Base of the losses whose critics are one ensemble network over ``obs ++ context ++ action``."""

    @dataclass
    class _AcceptedKeys:
        """Keys of the transition batch; change them with :meth:`set_keys`.

        Attributes:
            observation: Defaults to ``"observation"`` (also read under ``"next"``).
            task_context: Defaults to ``"task_context"`` (also read under ``"next"``).
            action: Defaults to ``"action"``.
            reward: read under ``"next"``. Defaults to ``"reward"``.
            terminated: read under ``"next"``. Defaults to ``"terminated"``.
        """

        observation: NestedKey = "observation"
        task_context: NestedKey = "task_context"
        action: NestedKey = "action"
        reward: NestedKey = "reward"
        terminated: NestedKey = "terminated"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    qvalue_network: EnsembleMLP | BodyEnsemble

    def __init__(self, actor_network: nn.Module, *, precision: Annotated[str, OneOf(tuple(PRECISIONS))]) -> None:
        super().__init__()
        self.precision = precision
        state = list(getattr(actor_network, "in_keys", ()))
        if len(state) != 2:
            raise ValueError(f"actor_network.in_keys: got {state}, expected the state's two keys (observation, "
                             "task context)")
        self.set_keys(observation=state[0], task_context=state[1])  # also fills in_keys

    def _set_in_keys(self) -> None:
        keys = self.tensor_keys
        now = [keys.observation, keys.task_context, keys.action]
        self._in_keys = [*now, *(("next", k) for k in (keys.observation, keys.task_context, keys.reward,
                                                       keys.terminated))]

    def _autocast(self) -> AbstractContextManager:
        dtype = PRECISIONS[self.precision]
        device = next(self.qvalue_network.parameters()).device.type
        return torch.autocast(device, dtype=dtype or torch.bfloat16, enabled=dtype is not None)

    def _state(self, td: TensorDictBase, *prefix: str) -> tuple[torch.Tensor, torch.Tensor]:
        keys = self.tensor_keys
        return td.get((*prefix, keys.observation)), td.get((*prefix, keys.task_context))

    def target_pairs(self) -> list[tuple[nn.Module, nn.Module]]:
        """``(target, online)`` network pairs that :meth:`update_targets` averages: the critics here."""
        return [(self.target_qvalue_network, self.qvalue_network)]

    @torch.no_grad()
    def update_targets(self, tau: float) -> None:
        """Polyak-average the target networks towards the online ones: ``target += tau (online - target)``."""
        for target, online in self.target_pairs():
            torch._foreach_lerp_(list(target.parameters()), list(online.parameters()), tau)
