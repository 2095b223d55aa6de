"""L_PR: the WAE's maximum mean discrepancy between latents and samples of the prior N(0, I).

The authors' code uses the inverse multiquadric kernel ``k(x, y) = C / (C + ||x - y||^2)`` with
``C = 2 * latent_dim * scale`` (scale 2) and leaves the diagonal terms out of the within-sample
sums (the unbiased estimator).

Example:
    >>> import torch
    >>> g = torch.Generator().manual_seed(0)
    >>> prior = torch.randn(512, 4, generator=g)
    >>> near = mmd(torch.randn(512, 4, generator=g), prior)
    >>> far = mmd(torch.randn(512, 4, generator=g) + 2.0, prior)
    >>> bool(near.abs() < 0.01), bool(far > 0.1)
    (True, True)
"""

from __future__ import annotations

import torch

KERNELS = ("imq", "rbf")


def kernel_matrix(x: torch.Tensor, y: torch.Tensor, *, kernel: str = "imq", scale: float = 2.0) -> torch.Tensor:
    """``k(x_i, y_j)`` for all pairs; ``scale`` sets ``C = 2 * latent_dim * scale`` (IMQ) or the RBF width."""
    distance = torch.cdist(x, y).pow(2)
    c = 2.0 * x.shape[-1] * scale
    if kernel == "imq":
        return c / (c + distance)
    if kernel == "rbf":
        return torch.exp(-distance / c)
    raise ValueError(f"unknown kernel {kernel!r}, expected one of {KERNELS}")


def mmd(x: torch.Tensor, y: torch.Tensor, *, kernel: str = "imq", scale: float = 2.0) -> torch.Tensor:
    """Unbiased MMD^2 between samples ``x`` ``[B, d]`` and ``y`` ``[B, d]`` (diagonals excluded)."""
    n = x.shape[0]
    if n < 2:
        raise ValueError("MMD needs at least two samples")
    off_diagonal = 1.0 - torch.eye(n, dtype=x.dtype, device=x.device)
    pairs = n * (n - 1)
    within_x = (kernel_matrix(x, x, kernel=kernel, scale=scale) * off_diagonal).sum() / pairs
    within_y = (kernel_matrix(y, y, kernel=kernel, scale=scale) * off_diagonal).sum() / pairs
    return within_x + within_y - 2.0 * kernel_matrix(x, y, kernel=kernel, scale=scale).mean()
