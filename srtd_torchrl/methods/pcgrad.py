"""PCGrad (Yu et al. 2020): gradient surgery over per-task losses, and PCGrad on TD3+BC.

:class:`PCGrad` is optimizer-side and works with any loss that can give per-sample values
(a TorchRL loss built with ``reduction="none"``): the per-task losses are the means of each
task's samples in the batch; their gradients come from **one** batched backward pass
(``torch.autograd.grad(..., is_grads_batched=True)``, a vmap over the task weightings of the
same graph; exact, since each task loss is a weighted sum of per-sample losses), or from one
backward per task with ``mode="loop"`` (same numbers, for losses vmap cannot trace). Both run
a backward over the whole batch per task. :meth:`PCGrad.step_tasks` instead takes task losses
computed on each task's own rows (:func:`split_by_task`), so that the T backward passes
together cost one pass over the batch; the TD3+BC methods do that by default
(``gradient_mode="split"``): :class:`FusedPCGradTD3BC` on the fused TD3+BC step
(``method=pcgrad``) and :class:`PCGradTD3BC` on TorchRL's ``TD3BCLoss``
(``method=pcgrad_torchrl``). Each task gradient is projected off every other task gradient it
conflicts with (negative dot product), the others visited in random order, and the
projections are summed.

Example:
    >>> import torch
    >>> g = torch.tensor([[1.0, 0.0], [-1.0, 1.0]])
    >>> project_conflicting(g, generator=torch.Generator().manual_seed(0))
    tensor([0.5000, 1.5000])
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from functools import partial
from typing import Annotated

import torch
from tensordict import TensorDictBase
from torchrl.objectives import LossModule

from srtd_torchrl.methods.fused_td3bc import FusedTD3BC
from srtd_torchrl.methods.td3bc import TD3BC
from srtd_torchrl.objectives.fused_td3bc import FusedTD3BCLoss
from srtd_torchrl.objectives.per_sample_td3bc import PerSampleTD3BCLoss
from srtd_torchrl.objectives.td3bc_lambda import TD3BC_ALPHA, td3bc_lambda
from srtd_torchrl.settings import NonNegativeInt, OneOf, Widths, checked

GRADIENT_MODES = ("batched", "loop")
TD3BC_GRADIENT_MODES = ("split", *GRADIENT_MODES)
GradientMode = Annotated[str, OneOf(TD3BC_GRADIENT_MODES)]


def project_conflicting(grads: torch.Tensor, *, generator: torch.Generator) -> torch.Tensor:
    """PCGrad's combined update from per-task gradients ``[T, P]``.

    Every projected gradient stays a linear combination of the task gradients, so the
    projections run on its ``T`` coefficients and the ``[T, T]`` Gram matrix: one ``[T, P]``
    product in all instead of a length-``P`` dot product per pair of tasks.
    """
    gram = (grads @ grads.T).tolist()
    tasks = len(grads)
    summed = [0.0] * tasks
    for i in range(tasks):
        coefficients = [0.0] * tasks
        coefficients[i] = 1.0
        for j in torch.randperm(tasks, generator=generator).tolist():
            if j == i:
                continue
            dot = sum(c * g for c, g in zip(coefficients, gram[j], strict=True))
            if dot < 0:
                coefficients[j] -= dot / max(gram[j][j], 1e-20)
        summed = [s + c for s, c in zip(summed, coefficients, strict=True)]
    return torch.tensor(summed, dtype=grads.dtype, device=grads.device) @ grads


def per_task_gradients(per_sample: torch.Tensor, task_id: torch.Tensor, params: Sequence[torch.Tensor], *,
                       mode: str = "batched") -> torch.Tensor:
    """``[T, P]`` gradients of each present task's mean loss w.r.t. ``params`` (flattened)."""
    tasks = task_id.unique()
    weights = (task_id.unsqueeze(0) == tasks.unsqueeze(1)).to(per_sample.dtype)
    weights = weights / weights.sum(1, keepdim=True)
    if mode == "batched":
        grads = torch.autograd.grad(per_sample, params, grad_outputs=weights, is_grads_batched=True,
                                    allow_unused=True)
        return torch.cat([_flat(g, p, batch=len(tasks)) for g, p in zip(grads, params, strict=True)], dim=1)
    if mode != "loop":
        raise ValueError(f"mode must be one of {GRADIENT_MODES}, got {mode!r}")
    return task_loss_gradients([per_sample @ w for w in weights], params, retain_graph=True)


def _flat(grad: torch.Tensor | None, param: torch.Tensor, *, batch: int | None = None) -> torch.Tensor:
    if grad is None:
        return torch.zeros(param.numel() if batch is None else (batch, param.numel()), device=param.device)
    return grad.reshape(-1) if batch is None else grad.reshape(batch, -1)


def split_by_task(batch: TensorDictBase, task_id: torch.Tensor) -> list[TensorDictBase]:
    """The rows of each present task, in ascending task order (one gather, then views)."""
    order = task_id.argsort(stable=True)
    counts = torch.bincount(task_id)
    return list(batch[order].split(counts[counts > 0].tolist()))


def task_loss_gradients(task_losses: Sequence[torch.Tensor], params: Sequence[torch.Tensor], *,
                        retain_graph: bool = False) -> torch.Tensor:
    """``[T, P]`` gradients of each scalar task loss w.r.t. ``params`` (``retain_graph`` when the losses share one)."""
    rows = []
    for loss in task_losses:
        grads = torch.autograd.grad(loss, params, retain_graph=retain_graph, allow_unused=True)
        rows.append(torch.cat([_flat(g, p) for g, p in zip(grads, params, strict=True)]))
    return torch.stack(rows)


class PCGrad:
    """Applies PCGrad to ``params`` and steps ``optimizer``.

    Args:
        optimizer: the optimizer of ``params``.
        params: the parameters the per-task losses are differentiated against.

    Keyword Args:
        mode: ``"batched"`` (one vmapped backward) or ``"loop"`` (one backward per task).
        seed: seed of the random projection order.
    """

    def __init__(self, optimizer: torch.optim.Optimizer, params: Iterable[torch.Tensor], *, mode: str = "batched",
                 seed: int = 0) -> None:
        self.optimizer, self.params, self.mode = optimizer, list(params), mode
        self.generator = torch.Generator().manual_seed(seed)

    def step(self, per_sample: torch.Tensor, task_id: torch.Tensor) -> torch.Tensor:
        """Projected step on the per-sample losses ``[B]`` of tasks ``task_id`` ``[B]``; returns the mean loss."""
        self._apply(per_task_gradients(per_sample, task_id, self.params, mode=self.mode))
        return per_sample.detach().mean()

    def step_tasks(self, task_losses: Sequence[torch.Tensor], sizes: Sequence[int]) -> torch.Tensor:
        """Projected step on scalar task losses, each over its task's ``sizes[t]`` rows; returns the batch mean."""
        self._apply(task_loss_gradients(task_losses, self.params))
        losses = torch.stack([loss.detach() for loss in task_losses])
        return losses @ (torch.tensor(sizes, dtype=losses.dtype, device=losses.device) / sum(sizes))

    def _apply(self, task_grads: torch.Tensor) -> None:
        combined = project_conflicting(task_grads, generator=self.generator)
        offset = 0
        for param in self.params:
            param.grad = combined[offset: offset + param.numel()].view_as(param).clone()
            offset += param.numel()
        self.optimizer.step()


DEFAULT_PCGRAD_LOSS = partial(PerSampleTD3BCLoss, bounds=(-1.0, 1.0), alpha=TD3BC_ALPHA, policy_noise=0.2,
                              noise_clip=0.5, loss_function="l2", reduction="none")
DEFAULT_FUSED_PCGRAD_LOSS = partial(FusedTD3BCLoss, reduction="none")


class PCGradSteps:
    """PCGrad's critic and actor steps for a TD3+BC method, mixed in before the method's class.

    The method has ``_update_targets``, and its ``loss_module`` gives per-sample losses
    (``reduction="none"``) from ``qvalue_loss`` / ``actor_loss`` and, for
    ``gradient_mode="split"``, per-sample ``(Q_1, BC)`` from ``actor_terms``. Gradient modes:
    ``"split"`` (each task's losses and gradients on its own rows, with the actor's ``lambda``
    over the whole batch), or ``"batched"`` / ``"loop"`` over the whole batch's per-sample
    losses (see :func:`per_task_gradients`). All three give the same gradients; ``"split"``
    draws the target smoothing noise per task sub-batch.
    """

    loss_module: LossModule
    optimizers: dict[str, torch.optim.Optimizer]
    policy_delay: int
    updates_done: int

    def _init_pcgrad(self, *, gradient_mode: str, seed: int) -> None:
        module = self.loss_module
        if getattr(module, "reduction", "none") != "none":
            raise ValueError("PCGrad needs per-sample losses: build the loss with reduction='none'")
        if gradient_mode == "split" and not hasattr(module, "actor_terms"):
            raise ValueError(f"gradient_mode='split' needs a loss with actor_terms (such as PerSampleTD3BCLoss); "
                             f"{type(module).__name__} has none: use 'batched'")
        self.gradient_mode = gradient_mode
        mode = "batched" if gradient_mode == "split" else gradient_mode
        self.pcgrad = {name: PCGrad(self.optimizers[name], self.optimizers[name].param_groups[0]["params"],
                                    mode=mode, seed=seed + offset)
                       for offset, name in enumerate(("critic", "actor"))}

    def get_extra_state(self) -> dict[str, torch.Tensor]:
        """The projection orders' generator states, so that a resumed run projects as the uninterrupted one."""
        return {name: pcgrad.generator.get_state() for name, pcgrad in self.pcgrad.items()}

    def set_extra_state(self, state: dict[str, torch.Tensor]) -> None:
        for name, pcgrad in self.pcgrad.items():
            pcgrad.generator.set_state(state[name])

    def _update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        actor_step = (self.updates_done + 1) % self.policy_delay == 0
        if self.gradient_mode == "split":
            losses = self._split_steps(split_by_task(batch, batch.get("task_id")), actor_step=actor_step)
        else:
            losses = self._batch_steps(batch, actor_step=actor_step)
        if actor_step:
            self._update_targets()
        return losses

    def _batch_steps(self, batch: TensorDictBase, *, actor_step: bool) -> dict[str, torch.Tensor]:
        task_id = batch.get("task_id")
        loss_qvalue, _ = self.loss_module.qvalue_loss(batch)
        losses = {"loss_qvalue": self.pcgrad["critic"].step(loss_qvalue, task_id)}
        if actor_step:
            loss_actor, _ = self.loss_module.actor_loss(batch)
            losses["loss_actor"] = self.pcgrad["actor"].step(loss_actor, task_id)
        return losses

    def _split_steps(self, tasks: list[TensorDictBase], *, actor_step: bool) -> dict[str, torch.Tensor]:
        sizes = [len(rows) for rows in tasks]
        critic_losses = [self.loss_module.qvalue_loss(rows)[0].mean() for rows in tasks]
        losses = {"loss_qvalue": self.pcgrad["critic"].step_tasks(critic_losses, sizes)}
        if actor_step:
            terms = [self.loss_module.actor_terms(rows) for rows in tasks]
            lmbd = td3bc_lambda(torch.cat([q for q, _ in terms]), alpha=self.loss_module.alpha)
            losses["loss_actor"] = self.pcgrad["actor"].step_tasks([(bc - lmbd * q).mean() for q, bc in terms],
                                                                  sizes)
        return losses


@checked
class FusedPCGradTD3BC(PCGradSteps, FusedTD3BC):
    """PCGrad over per-task TD3+BC losses on the fused step (``method=pcgrad``).

    Takes :class:`~srtd_torchrl.methods.FusedTD3BC`'s arguments (``precision="bf16"`` too, not
    ``compile``; ``row_blocks`` in the split and loop modes: ``"batched"``'s one vmapped backward runs
    PyTorch's kernels, which numpy's products cannot run under); the loss is a
    ``FusedTD3BCLoss`` with ``reduction="none"``, whose per-sample
    actor losses carry each sample's own BC term. Appendix B.2: 6x160 networks, otherwise Table 1.

    Keyword Args:
        gradient_mode: ``"split"``, ``"batched"`` or ``"loop"`` (see :class:`PCGradSteps`).
        seed: seed of the projection order.
    """

    def __init__(self, *, loss: Callable[..., LossModule] = DEFAULT_FUSED_PCGRAD_LOSS,
                 hidden: Widths = (160,) * 6, gradient_mode: GradientMode = "split", seed: NonNegativeInt = 0,
                 compile: bool = False, row_blocks: bool = True, **kwargs) -> None:
        if compile:
            raise ValueError("compile: PCGrad's per-task sub-batches change shape every update; use compile=False")
        super().__init__(loss=loss, hidden=hidden, row_blocks=row_blocks and gradient_mode != "batched", **kwargs)
        self._init_pcgrad(gradient_mode=gradient_mode, seed=seed)


@checked
class PCGradTD3BC(PCGradSteps, TD3BC):
    """PCGrad over per-task TD3+BC losses on TorchRL's ``TD3BCLoss`` (``method=pcgrad_torchrl``).

    Takes :class:`~srtd_torchrl.methods.TD3BC`'s arguments; the loss must use
    ``reduction="none"``, and by default is :class:`~srtd_torchrl.objectives.PerSampleTD3BCLoss`,
    so that each task's actor loss has that task's BC term. Appendix B.2: 6x160 networks,
    otherwise Table 1.

    Keyword Args:
        gradient_mode: ``"split"``, ``"batched"`` or ``"loop"`` (see :class:`PCGradSteps`).
        seed: seed of the projection order.
    """

    def __init__(self, *, loss: Callable[..., LossModule] = DEFAULT_PCGRAD_LOSS,
                 hidden: Widths = (160,) * 6, gradient_mode: GradientMode = "split", seed: NonNegativeInt = 0,
                 **kwargs) -> None:
        super().__init__(loss=loss, hidden=hidden, **kwargs)
        self._init_pcgrad(gradient_mode=gradient_mode, seed=seed)
