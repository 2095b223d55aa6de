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

from collections.abc import Sequence

import torch

from srtd_torchrl.modules.row_threads import map_over_threads

KERNELS = ("imq", "rbf")
BLOCK_ROWS = 256  # rows of a kernel matrix computed at a time: 2 MB at a batch of 2048


def kernel_matrix(x: torch.Tensor, y: torch.Tensor, *, kernel: str = "imq", scale: float = 2.0) -> torch.Tensor:
    """``k(x_i, y_j)`` for all pairs; ``scale`` sets ``C = 2 * latent_dim * scale`` (IMQ) or the RBF width."""
    distance = torch.cdist(x, y).pow(2)
    c = 2.0 * x.shape[-1] * scale
    if kernel == "imq":
        return c / (c + distance)
    if kernel == "rbf":
        return torch.exp(-distance / c)
    raise ValueError(f"unknown kernel {kernel!r}, expected one of {KERNELS}")


def mmd(x: torch.Tensor, y: torch.Tensor, *, kernel: str = "imq", scale: float = 2.0,
        block_rows: int = BLOCK_ROWS) -> torch.Tensor:
    """Unbiased MMD^2 between samples ``x`` ``[B, d]`` and ``y`` ``[B, d]`` of the prior (diagonals excluded).

    The value is ``mean_{i != j} k(x_i, x_j) + mean_{i != j} k(y_i, y_j) - 2 mean_{i, j} k(x_i, y_j)``
    over :func:`kernel_matrix`. It is computed ``block_rows`` rows of each kernel matrix at a time, and
    the gradient with respect to ``x`` in the same pass (analytically: ``dk/dD`` is ``-k^2 / C`` for IMQ
    and ``-k / C`` for RBF), so no ``[B, B]`` matrix is kept for the backward. ``y`` takes no gradient.
    """
    if x.shape[0] < 2:
        raise ValueError("MMD needs at least two samples")
    if kernel not in KERNELS:
        raise ValueError(f"unknown kernel {kernel!r}, expected one of {KERNELS}")
    if y.requires_grad:
        raise ValueError("y is a sample of the prior and takes no gradient")
    return _BlockMMD.apply(x, y, kernel, scale, block_rows)


class _BlockMMD(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: torch.Tensor, y: torch.Tensor, kernel: str, scale: float, block_rows: int) -> torch.Tensor:
        n, c = x.shape[0], 2.0 * x.shape[-1] * scale
        pairs = n * (n - 1)
        gradient = ctx.needs_input_grad[0]
        sums = dict(c=c, kernel=kernel, block_rows=block_rows)
        sum_xx, trace_xx, grad_xx = _kernel_sums(x, x, **sums, gradient=gradient)
        sum_yy, trace_yy, _ = _kernel_sums(y, y, **sums, gradient=False)
        sum_xy, _, grad_xy = _kernel_sums(x, y, **sums, gradient=gradient)
        if gradient:  # x appears on both sides of k(x_i, x_j): twice the one-sided gradient
            ctx.save_for_backward(2.0 * grad_xx / pairs - 2.0 * grad_xy / (n * y.shape[0]))
        return (sum_xx - trace_xx) / pairs + (sum_yy - trace_yy) / pairs - 2.0 * sum_xy / (n * y.shape[0])

    @staticmethod
    def backward(ctx, grad_output: torch.Tensor):
        (grad_x,) = ctx.saved_tensors
        return grad_output * grad_x, None, None, None, None


def _kernel_sums(a: torch.Tensor, b: torch.Tensor, *, c: float, kernel: str, block_rows: int, gradient: bool
                 ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """``(sum_ij k(a_i, b_j), sum_i k(a_i, a_i), d/da of the first)``, ``block_rows`` rows at a time; the
    second is the within-sample matrix's trace, for ``b is a`` (0 otherwise: the MMD uses no other).

    A block comes from one in-place ``addmm_`` on its bias (``|a|^2 + |b|^2 - 2 a b^T``, as ``torch.cdist``
    computes squared distances for more than 25 rows, with ``C`` already in the bias for IMQ; ``addmm``
    would copy the bias into a new block first) and is overwritten in place,
    so each block is written once and stays in cache. IMQ keeps ``r = 1 / (C + D)`` (``k = C r``,
    ``dk/dD = -C r^2``) and scales the sums by ``C`` once at the end. One ``linear`` with ``[b, 1]^T``
    gives both sums the gradient needs: ``block @ b`` with its 4 columns ran at about 11 GFLOP/s here,
    the ``linear`` 3.4x faster than it and the row sums together.

    A within-sample matrix (``b is a``) is computed from each block of rows' diagonal on, 56% of the
    matrix at 2048 rows in blocks of 256: the part right of the diagonal block counts twice, and its column
    sums (``[b, 1]^T @ block``, 10x faster than ``block^T @ [b, 1]``) give the later rows' share of their
    gradient.

    Inside a training update whose row blocks took the cores, the blocks are shared out over their threads
    (:func:`~srtd_torchrl.modules.row_threads.map_over_threads`, the triangle's blocks in an order that
    gives two threads equal areas), each thread's partial sums added in thread order. An MMD of 2048
    latents, forward and backward, on the 2-core Zen 4 EPYC of ``benchmarks/README.md``: 28-29 ms on one
    thread as whole matrices, 22 ms as triangles, 18 ms as triangles on two threads.
    """
    imq, symmetric = kernel == "imq", b is a
    norms_a, norms_b = a.pow(2).sum(-1, keepdim=True), b.pow(2).sum(-1)
    if imq:
        norms_a = norms_a + c
    row_sums = a.new_empty(a.shape[0], a.shape[1] + 1) if gradient else None  # sum_j w_ij b_j, sum_j w_ij
    b_and_ones_t = torch.cat([b, b.new_ones(b.shape[0], 1)], dim=1).T.contiguous() if gradient else None

    def blocks(starts: Sequence[int]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        total, trace = a.new_zeros(()), a.new_zeros(())
        column_sums = a.new_zeros(a.shape[1] + 1, b.shape[0]) if gradient and symmetric else None  # transposed
        for start in starts:
            stop, first = min(start + block_rows, a.shape[0]), start if symmetric else 0  # first column
            rows = a[start:stop]
            block = (norms_a[start:stop] + norms_b[first:]).addmm_(rows, b[first:].T, alpha=-2.0)  # no bias copy
            if imq:
                block.reciprocal_()  # r = 1 / (C + D)
            else:
                block.div_(-c).exp_()  # k = exp(-D / C)
            if symmetric:
                diagonal = block[:, :stop - start]
                total += 2.0 * block.sum() - diagonal.sum()
                trace += diagonal.diagonal().sum()
            else:
                total += block.sum()
            if gradient:
                if imq:
                    block.square_()  # -dk/dD / C = r^2
                # d/da_i sum_j k(a_i, b_j) = sum_j dk/dD_ij 2 (a_i - b_j)
                row_sums[start:stop] = torch.nn.functional.linear(block, b_and_ones_t[:, first:])
                if symmetric:  # the rows right of the diagonal block see these rows in their columns
                    column_sums[:, stop:] += b_and_ones_t[:, start:stop] @ block[:, stop - start:]  # 10x block.T @ b
        return total, trace, column_sums

    starts = list(range(0, a.shape[0], block_rows))
    if symmetric:  # first, last, second, second to last, ...: two halves of equal area
        starts = [starts[k // 2] if k % 2 == 0 else starts[-1 - k // 2] for k in range(len(starts))]
    shares = map_over_threads(blocks, starts)
    (total, trace, _), *others = shares
    for other_total, other_trace, _ in others:  # in thread order
        total, trace = total + other_total, trace + other_trace
    grad = None
    if gradient:
        if symmetric:
            for _, _, column_sums in shares:
                row_sums += column_sums.T
        grad = (a * row_sums[:, -1:] - row_sums[:, :-1]).mul_(-2.0 * c if imq else -2.0 / c)
    if imq:
        total, trace = total * c, trace * c
    return total, trace, grad
