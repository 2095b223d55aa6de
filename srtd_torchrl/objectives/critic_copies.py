"""Freshly initialized critic copies for the TorchRL losses that expand one critic into several.

``TD3BCLoss`` and ``CQLLoss`` are given one critic and keep ``num_qvalue_nets`` copies of its
parameters (``LossModule.convert_to_functional(..., expand_dim=n)``). TorchRL draws each copy's
weights uniformly between the min and the max of the given weight tensor. For a He-normal
layer that range is about +-4 to +-5 standard deviations, so every copy starts at 2.2-2.8x He's
standard deviation per layer (more weights, wider range), and a 3x256 critic's outputs start
roughly 30x larger than the appendix's "He initialize" gives. :func:`reinitialize_critic_copies`
replaces every copy, and its target, with an independently initialized network built the way
the critic passed to the loss was.

Example:
    >>> import torch
    >>> from torchrl.objectives import TD3BCLoss
    >>> from srtd_torchrl.modules import make_deterministic_actor, make_qvalue
    >>> sizes = dict(observation_dim=3, context_dim=2, action_dim=2, hidden=(64,))
    >>> loss = TD3BCLoss(actor_network=make_deterministic_actor(**sizes), qvalue_network=make_qvalue(**sizes),
    ...                  bounds=(-1.0, 1.0))
    >>> reinitialize_critic_copies(loss, lambda: make_qvalue(**sizes))
    >>> weight = loss.qvalue_network_params["module", "net", "0", "weight"]  # [copies, 64, 3 + 2 + 2]
    >>> bool((weight.std(dim=(1, 2)) < 1.2 * (2 / 7) ** 0.5).all())  # He's std for a fan-in of 7
    True
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.objectives import LossModule


def _shapes(params: TensorDict) -> dict:
    return {key: tuple(value.shape) for key, value in params.items(True, True)}


def reinitialize_critic_copies(loss: LossModule, make_critic: Callable[[], nn.Module], *,
                               name: str = "qvalue_network") -> None:
    """Give each of ``loss``'s ``<name>_params`` copies (and their targets) a fresh ``make_critic()``'s weights.

    A loss that keeps the critic it was given as one network (no leading copies dimension) is
    left as it is.

    ``make_critic`` must build the same network as the critic the loss was given (same
    parameter names and shapes); buffers (e.g. an observation normalizer's statistics) are
    copied from the fresh networks too.
    """
    params = getattr(loss, f"{name}_params")
    if not params.batch_size:  # one critic, kept as given: nothing was re-drawn
        return
    copies = params.batch_size[0]
    fresh = torch.stack([TensorDict.from_module(make_critic()) for _ in range(copies)]).detach()
    if _shapes(fresh) != _shapes(params):
        raise ValueError(f"make_critic: its parameters {_shapes(fresh)} are not the loss's {name} parameters "
                         f"{_shapes(params)}")
    with torch.no_grad():
        params.data.update_(fresh)
        target = getattr(loss, f"target_{name}_params", None)
        if target is not None:
            target.data.update_(fresh)
