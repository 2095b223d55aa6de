"""The paper's four embedding networks (appendix Table 3, Algorithm 1).

With ``n`` the sub-trajectory length and a window of positions ``t-n .. t+n-1`` (``t`` at
position ``n``, see :mod:`srtd_torchrl.data.samplers`):

* skill encoder ``q_phi``: the 2n-step ``d = (s, a)_{t-n..t+n-1}`` -> skill ``b``;
* skill decoder ``p_phi``: ``(s, b)`` -> ``a``;
* task encoder ``q_theta``: the n-step past ``tau_t = (s, a, r)_{t-n..t-1}`` and ``s_t`` -> ``z``;
* task decoder ``p_theta``: ``(s, a, z)`` -> ``(s', r)``.

Encoders are deterministic (the WAE view: the prior is matched by MMD, not by a KL term).
Positions outside the episode (``window_mask`` False) are zeroed before encoding, which is
also what the evaluation-time rolling window holds before an episode has ``n`` past steps.
With ``row_blocks`` (the default) each network runs its MLP through
:func:`~srtd_torchrl.modules.row_threads.mlp_over_row_blocks`, which splits a training batch's
rows over the threads and leaves small batches (an evaluation's) to PyTorch. With ``precision="bf16"``
a network's forward is autocast's (each layer ``bf16(x @ W + b)``, in the row blocks or under autocast
on PyTorch's kernels); its weights stay float32, and in the row blocks so do its gradient sums.

Example:
    >>> import torch
    >>> enc = TaskEncoder(observation_dim=3, action_dim=2, n=4, latent_dim=4, hidden=(16, 16))
    >>> obs, act, rew = torch.zeros(5, 4, 3), torch.zeros(5, 4, 2), torch.zeros(5, 4, 1)
    >>> enc(obs, act, rew, torch.ones(5, 4, dtype=torch.bool), torch.zeros(5, 3)).shape
    torch.Size([5, 4])
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from srtd_torchrl.modules.mlp import make_mlp
from srtd_torchrl.modules.row_threads import PRODUCTS, mlp_over_row_blocks, mlp_with_products


def _masked(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return x * mask.unsqueeze(-1).to(x.dtype)


def _per_row(net: nn.Module, x: torch.Tensor, row_blocks: bool, precision: str) -> torch.Tensor:
    """``net`` over the rows of ``x`` ``[..., features]`` as one 2-D batch, in row blocks on threads
    with ``row_blocks``, its products in ``precision`` (``"fp32"`` or ``"bf16"``).

    A linear layer's output on a 3-D input is a view of a 2-D product, and the in-place ReLU on
    that view made autograd rebuild the whole activation in backward (a fill and two copies per
    layer, about 10% of an embedding update at batch 2048).
    """
    rows, products = x.reshape(-1, x.shape[-1]), PRODUCTS[precision]
    out = mlp_over_row_blocks(net, rows, products=products) if row_blocks else mlp_with_products(
        net, rows, products=products)
    return out.view(*x.shape[:-1], -1)


class SkillEncoder(nn.Module):
    """``q_phi``: ``b = MLP(flatten((s, a)_{t-n..t+n-1}))`` (3x256 in Table 3)."""

    def __init__(self, *, observation_dim: int, action_dim: int, n: int, latent_dim: int = 4,
                 hidden: Sequence[int] = (256, 256, 256), row_blocks: bool = True, precision: str = "fp32") -> None:
        super().__init__()
        self.n, self.row_blocks, self.precision = n, row_blocks, precision
        self.net = make_mlp(2 * n * (observation_dim + action_dim), latent_dim, hidden=hidden)

    def forward(self, observation: torch.Tensor, action: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """``observation`` ``[B, 2n, obs]``, ``action`` ``[B, 2n, act]``, ``mask`` ``[B, 2n]`` -> ``[B, latent]``."""
        x = torch.cat([_masked(observation, mask), _masked(action, mask)], dim=-1)
        return _per_row(self.net, x.flatten(-2), self.row_blocks, self.precision)


class SkillDecoder(nn.Module):
    """``p_phi``: ``a = tanh(MLP(s ++ b))`` (3x256 in Table 3)."""

    def __init__(self, *, observation_dim: int, action_dim: int, latent_dim: int = 4,
                 hidden: Sequence[int] = (256, 256, 256), row_blocks: bool = True, precision: str = "fp32") -> None:
        super().__init__()
        self.row_blocks, self.precision = row_blocks, precision
        self.net = make_mlp(observation_dim + latent_dim, action_dim, hidden=hidden)

    def forward(self, observation: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        x = torch.cat([observation, latent], dim=-1)
        return torch.tanh(_per_row(self.net, x, self.row_blocks, self.precision))


class TaskEncoder(nn.Module):
    """``q_theta``: ``z = MLP(flatten((s, a, r)_{t-n..t-1}) ++ s_t)`` (2x256 in Table 3)."""

    def __init__(self, *, observation_dim: int, action_dim: int, n: int, latent_dim: int = 4,
                 hidden: Sequence[int] = (256, 256), row_blocks: bool = True, precision: str = "fp32") -> None:
        super().__init__()
        self.n, self.observation_dim, self.action_dim = n, observation_dim, action_dim
        self.row_blocks, self.precision = row_blocks, precision
        self.net = make_mlp(n * (observation_dim + action_dim + 1) + observation_dim, latent_dim, hidden=hidden)

    def forward(self, observation: torch.Tensor, action: torch.Tensor, reward: torch.Tensor, mask: torch.Tensor,
                current_observation: torch.Tensor) -> torch.Tensor:
        """Past ``[B, n, ...]`` tensors with ``mask`` ``[B, n]``, and ``s_t`` ``[B, obs]`` -> ``[B, latent]``."""
        past = torch.cat([_masked(observation, mask), _masked(action, mask), _masked(reward, mask)], dim=-1)
        x = torch.cat([past.flatten(-2), current_observation], dim=-1)
        return _per_row(self.net, x, self.row_blocks, self.precision)


class TaskDecoder(nn.Module):
    """``p_theta``: ``(s', r) = MLP(s ++ a ++ z)`` (2x256 in Table 3); returns ``(s', r)``.

    ``residual=True`` predicts the change instead, ``s' = s + MLP(s ++ a ++ z)[:obs]``, the usual
    parameterization of learned dynamics models (e.g. MBPO's). It is not the paper's: its decoder,
    the default, predicts ``s'`` itself, which must then reproduce every observation dimension
    that barely moves in one step.
    """

    def __init__(self, *, observation_dim: int, action_dim: int, latent_dim: int = 4,
                 hidden: Sequence[int] = (256, 256), residual: bool = False, row_blocks: bool = True,
                 precision: str = "fp32") -> None:
        super().__init__()
        self.observation_dim, self.residual = observation_dim, residual
        self.row_blocks, self.precision = row_blocks, precision
        self.net = make_mlp(observation_dim + action_dim + latent_dim, observation_dim + 1, hidden=hidden)

    def forward(self, observation: torch.Tensor, action: torch.Tensor, latent: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([observation, action, latent], dim=-1)
        out = _per_row(self.net, x, self.row_blocks, self.precision)
        next_observation = out[..., : self.observation_dim]
        if self.residual:
            next_observation = observation + next_observation
        return next_observation, out[..., self.observation_dim:]
