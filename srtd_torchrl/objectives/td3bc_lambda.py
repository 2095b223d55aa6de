"""TD3+BC's trade-off ``lambda = alpha / mean_i |Q(s_i, pi(s_i))|``, taken over a whole batch.

Fujimoto & Gu normalize the Q term of the actor's loss by the batch's mean absolute Q, detached,
so that ``alpha`` sets the balance between Q and behaviour cloning whatever the scale of the
returns. Every TD3+BC loss here takes it from this one place; PCGrad calls it on the concatenated
``Q`` values of its per-task sub-batches, so each task's loss carries the whole batch's ``lambda``.

Example:
    >>> import torch
    >>> td3bc_lambda(torch.tensor([1.0, -3.0]), alpha=2.5)
    tensor(1.2500)
"""

from __future__ import annotations

import torch

TD3BC_ALPHA = 2.5  # appendix Table 1 (and Fujimoto & Gu): the default of every TD3+BC loss here


def td3bc_lambda(q: torch.Tensor, *, alpha: float) -> torch.Tensor:
    """``alpha / mean|q|`` over every element of ``q``, detached from the graph."""
    return alpha / q.abs().mean().detach()
