"""What every offline method is: networks, a TorchRL ``LossModule`` and an update rule.

A method is built from ``conf/method/<name>.yaml`` by Hydra (``_target_``), given the sizes
of the data. The trainer only calls :meth:`OfflineMethod.update` and reads
:attr:`OfflineMethod.policy`; everything else is the method's own business, so a custom
method (or a custom loss in ``method.loss``) plugs in without touching the trainer.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.objectives import LossModule

from srtd_torchrl.modules.row_threads import row_block_step


class Learner(nn.Module, ABC):
    """Anything the trainer can train: a ``loss_module``, optimizers and an update rule.

    Attributes:
        loss_module: the TorchRL loss; its ``forward(td)`` returns the ``loss_*`` entries.
        optimizers: named optimizers, saved and restored with checkpoints.
        num_updates: the update count as a buffer (it travels with ``state_dict``); read
            :attr:`updates_done` instead, which never waits for a GPU.
    """

    def __init__(self) -> None:
        super().__init__()
        self.optimizers: dict[str, torch.optim.Optimizer] = {}
        self.register_buffer("num_updates", torch.zeros((), dtype=torch.int64))
        self._updates_done = 0
        self.register_load_state_dict_post_hook(_read_update_count)

    loss_module: LossModule

    @property
    def updates_done(self) -> int:
        """Updates so far, kept on the host beside the ``num_updates`` buffer."""
        return self._updates_done

    @abstractmethod
    def _update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """One gradient step on ``batch``; returns the detached losses."""

    def update(self, batch: TensorDictBase) -> TensorDict:
        """One update: losses as a TensorDict of detached scalars. Once a network runs in row blocks, the
        rest of the update leaves the cores to them (:func:`~srtd_torchrl.modules.row_threads.row_block_step`)."""
        with row_block_step():
            losses = self._update(batch)
        self._updates_done += 1
        self.num_updates.fill_(self._updates_done)
        return TensorDict({k: v.detach() for k, v in losses.items()}, batch_size=[])

    def optimizer_state(self) -> dict[str, Any]:
        return {name: opt.state_dict() for name, opt in self.optimizers.items()}

    def load_optimizer_state(self, state: dict[str, Any]) -> None:
        for name, opt in self.optimizers.items():
            opt.load_state_dict(state[name])


def _read_update_count(module: Learner, incompatible_keys: Any) -> None:
    module._updates_done = int(module.num_updates)


class OfflineMethod(Learner):
    """An offline RL method: a :class:`Learner` with an acting policy."""

    @property
    @abstractmethod
    def policy(self) -> TensorDictModuleBase:
        """The acting policy (reads ``observation`` and ``task_context``, writes ``action``)."""


class DelayedActorMethod(OfflineMethod):
    """TD3's update rule: a critic step every update; an actor step and a target update every ``policy_delay``.

    A subclass sets ``policy_delay``, the ``"actor"`` and ``"critic"`` optimizers and
    ``_qvalue_loss`` / ``_actor_loss`` (``batch -> (loss, metadata)``, as TorchRL's TD3 losses
    give them), and implements :meth:`_update_targets`.
    """

    policy_delay: int
    _qvalue_loss: Callable[[TensorDictBase], tuple[torch.Tensor, Any]]
    _actor_loss: Callable[[TensorDictBase], tuple[torch.Tensor, Any]]

    def _update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        losses = {"loss_qvalue": self._critic_step(batch)}
        if (self.updates_done + 1) % self.policy_delay == 0:
            losses["loss_actor"] = self._actor_step(batch)
            self._update_targets()
        return losses

    def _critic_step(self, batch: TensorDictBase) -> torch.Tensor:
        """One step of the ``"critic"`` optimizer on :attr:`_qvalue_loss`; returns the loss."""
        loss_qvalue, _ = self._qvalue_loss(batch)
        step(self.optimizers["critic"], loss_qvalue)
        return loss_qvalue

    def _actor_step(self, batch: TensorDictBase) -> torch.Tensor:
        """One step of the ``"actor"`` optimizer on :attr:`_actor_loss`; returns the loss."""
        loss_actor, _ = self._actor_loss(batch)
        step(self.optimizers["actor"], loss_actor)
        return loss_actor

    @abstractmethod
    def _update_targets(self) -> None:
        """Move the target networks towards the online ones."""


def trainable(tensors: Iterable[torch.Tensor]) -> list[torch.Tensor]:
    """The tensors that take gradients: a TorchRL loss's ``*_network_params`` also hold the networks'
    buffers (an observation normalizer's mean and std), which no optimizer or gradient call should get."""
    return [t for t in tensors if t.requires_grad]


def step(optimizer: torch.optim.Optimizer, loss: torch.Tensor) -> None:
    """``zero_grad``, ``backward``, ``step``."""
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
