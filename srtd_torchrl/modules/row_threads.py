"""An MLP's forward and backward over blocks of rows, one block per thread, on numpy's one-thread BLAS.

The embedding decoders run their MLPs on every row of a window batch (16,384 rows for the skill
decoder at the paper's batch). Their products stream activations of 16 MB through the cores, and
PyTorch's MKL kernels on two OpenMP threads ran them at 120-130 GFLOP/s on the Zen 2 EPYC of
``benchmarks/README.md``. :func:`mlp_over_row_blocks` instead gives each of ``torch.get_num_threads()``
threads its own block of rows and takes it through the whole MLP, forward and backward, ``PART_ROWS``
rows at a time so that a part's activations stay in cache from one layer to the next. The products
are numpy's BLAS on one thread per call (OpenBLAS in numpy's wheels, faster than MKL on that CPU;
numpy releases the GIL while it runs them). The threads meet twice per call, not once per op. Each
layer's weight gradient is the sum of the parts' products, so the rounding differs from PyTorch's at
float32 level; a run stays reproducible for a given thread count.

:func:`ensemble_over_row_blocks` does the same for the stacked members of an
:class:`~srtd_torchrl.modules.EnsembleMLP` (the fused losses' twin critics), each thread taking its
rows through every member. A batch needs ``MIN_BLOCK_ROWS`` rows per thread: the fused TD3+BC step at
the paper's batch (640 rows per thread on two) ran 1.09x faster in blocks on the Zen 2 EPYC, and
1.09x on one thread, as each job of a two-job ``local_parallel`` sweep trains; TD3+BC at batch 256 on
one thread gained nothing.

With ``products=torch.bfloat16`` (the embedding stage's ``precision: bf16``) the blocks multiply on
PyTorch's one-thread oneDNN kernels instead, and the forward is autocast's to the bit: each layer's
output is ``bf16(x @ W + b)``, kept in bfloat16 (so the backward reads half the bytes and rounds
nothing again). The backward's products are bfloat16 and every sum of them float32: a layer's weight
and bias gradients over a thread's parts, and the threads' partial sums. On the 2-core Zen 4 EPYC VM of
``benchmarks/README.md`` (AVX512-BF16) a ``[1024, 256] x [256, 256]`` product ran at 155-167 GFLOP/s
in bfloat16 on one thread against 73-78 in float32.

A training call's hidden-layer outputs come from a :class:`~srtd_torchrl.modules.workspace.Workspace`,
so each update writes them into the memory the last one used: fresh, they cost a pre-training update
8,000-12,000 page faults.

Calling it limits numpy's BLAS to one thread per call for the rest of the process (two threads
calling a two-thread OpenBLAS at once would share its one pool).

Inside :func:`row_block_step` (every :meth:`~srtd_torchrl.methods.base.Learner.update` opens one), the
first MLP that runs in row blocks hands the cores to them for the rest of the update: PyTorch's own ops
(the losses, the optimizer, the MMD, the sampler's gathers) then run on one thread, and the row blocks on
the count the update started with, which comes back at its end. Those ops are elementwise or small at
these sizes, and each one on two OpenMP threads that sleep between ops paid for waking one: 65 us for a
40,000-float multiply on the 2-core Zen 4 EPYC VM of ``benchmarks/README.md`` (5 us on one thread), and
an MMD of 2048 latents took 30-38 ms on two threads against 20-26 ms on one.

Example:
    >>> import torch
    >>> from srtd_torchrl.modules.mlp import make_mlp
    >>> net = make_mlp(5, 2, hidden=(8, 8))
    >>> x = torch.randn(4096, 5)
    >>> torch.allclose(mlp_over_row_blocks(net, x, min_block_rows=1024), net(x), atol=1e-5)
    True
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import queue
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import TypeVar

import numpy as np
import torch
from threadpoolctl import threadpool_limits
from torch import nn
from torch.autograd.function import once_differentiable

from srtd_torchrl.modules.workspace import Workspace
from srtd_torchrl.threads import idle_threads_spin, torch_threads

T, R = TypeVar("T"), TypeVar("R")
Array = np.ndarray | torch.Tensor  # what the blocks compute on: numpy views (float32) or tensors (bfloat16)
MIN_BLOCK_ROWS = 512  # fewer rows per thread and PyTorch's own kernels run the MLP (benchmarks/README.md)
PART_ROWS = 1024  # a thread takes its block through every layer this many rows at a time (1 MB activations)
PRODUCTS = {"fp32": torch.float32, "bf16": torch.bfloat16}  # a network's ``precision`` -> its products' dtype


def mlp_over_row_blocks(net: nn.Module, x: torch.Tensor, *, min_block_rows: int = MIN_BLOCK_ROWS,
                        products: torch.dtype = torch.float32) -> torch.Tensor:
    """``net(x)`` for ``x`` ``[rows, features]``, in row blocks on threads where that applies.

    ``net`` is a sequence of ``nn.Linear`` layers with a ReLU after each but the last (a TorchRL
    ``MLP`` from :func:`~srtd_torchrl.modules.mlp.make_mlp`). Anything else, and inputs that
    :func:`row_blocks_apply` refuses, go through :func:`mlp_with_products`. ``products`` is the
    dtype the layers multiply in, ``torch.float32`` or ``torch.bfloat16``; the output is float32.
    """
    arithmetic, layers = _arithmetic(products), linear_layers(net)
    if layers is not None:
        params = [p for layer in layers for p in (layer.weight, layer.bias)]
        if row_blocks_apply(x, params, min_block_rows=min_block_rows):
            return _RowBlocksMLP.apply(x.contiguous(), take_cores(), False, arithmetic, *params)
    return mlp_with_products(net, x, products=products)


def mlp_with_products(net: nn.Module, x: torch.Tensor, *, products: torch.dtype = torch.float32) -> torch.Tensor:
    """``net(x)`` on PyTorch's kernels, its products in ``products``: float32, or bfloat16 under autocast
    (the output cast back to float32).

    Example:
        >>> from srtd_torchrl.modules.mlp import make_mlp
        >>> mlp_with_products(make_mlp(5, 2, hidden=(8,)), torch.randn(3, 5), products=torch.bfloat16).dtype
        torch.float32
    """
    if _arithmetic(products) is _Float32:
        return net(x)
    with torch.autocast(x.device.type, dtype=torch.bfloat16):
        return net(x).float()


def ensemble_over_row_blocks(x: torch.Tensor, weights: Sequence[torch.Tensor], biases: Sequence[torch.Tensor]
                             ) -> torch.Tensor:
    """``K`` stacked ReLU MLPs on one ``x`` ``[rows, in]``, in row blocks: ``[K, rows, out]``.

    ``weights[i]`` is ``[K, in_i, out_i]`` and ``biases[i]`` ``[K, 1, out_i]``, as in
    :class:`~srtd_torchrl.modules.EnsembleMLP`, which calls this where :func:`row_blocks_apply` holds.
    Each thread takes its rows through every member.
    """
    params = [p for pair in zip(weights, biases, strict=True) for p in pair]
    return _RowBlocksMLP.apply(x.contiguous(), take_cores(), True, _ARITHMETIC[torch.float32], *params)


def row_blocks_apply(x: torch.Tensor, params: Sequence[torch.Tensor], *, min_block_rows: int = MIN_BLOCK_ROWS
                     ) -> bool:
    """Whether an MLP with ``params`` runs ``x`` in row blocks: float32 CPU tensors, matmul precision
    ``"highest"``, no autocast or compiling, ``min_block_rows`` rows for each thread, and, on several
    threads, OpenMP threads that sleep when idle (a spinning one holds the core a helper needs: the
    fused TD3+BC step ran at 0.58x under libgomp's 300,000 turns; :func:`~srtd_torchrl.threads.idle_threads_spin`)."""
    threads = block_threads()
    return (x.dim() == 2 and x.shape[0] >= threads * min_block_rows and (threads == 1 or not idle_threads_spin())
            and all(t.device.type == "cpu" and t.dtype == torch.float32 for t in (x, *params))
            and torch.get_float32_matmul_precision() == "highest" and not torch.is_autocast_enabled("cpu")
            and not torch.compiler.is_compiling())


class _Step:
    """An update in progress: PyTorch's thread count when it began, and whether the row blocks took the cores."""

    def __init__(self, threads: int) -> None:
        self.threads, self.handed_over = threads, False


_step: _Step | None = None  # one update at a time per process, as the pool serves one caller at a time


@contextlib.contextmanager
def row_block_step() -> Iterator[None]:
    """One training update in which the row blocks, from their first call on, own the cores.

    From the first MLP run in row blocks to the end of the block, PyTorch's intra-op pool has one thread
    and the row blocks run on the count it had when the block began; the count comes back at the end,
    also on an error. An update with no row blocks (a small batch, bfloat16, a GPU) keeps PyTorch's
    threads throughout. A nested block is part of the outer one.

    Example:
        >>> import torch
        >>> from srtd_torchrl.modules.mlp import make_mlp
        >>> threads = torch.get_num_threads()
        >>> torch.set_num_threads(2)
        >>> with row_block_step():
        ...     y = mlp_over_row_blocks(make_mlp(5, 2, hidden=(8,)), torch.randn(2048, 5))
        ...     inside = torch.get_num_threads()
        >>> inside, torch.get_num_threads()
        (1, 2)
        >>> torch.set_num_threads(threads)
    """
    global _step
    if _step is not None:
        yield
        return
    _step = _Step(torch.get_num_threads())
    try:
        yield
    finally:
        step, _step = _step, None
        if step.handed_over:
            torch.set_num_threads(step.threads)


def block_threads() -> int:
    """How many threads the row blocks run on: PyTorch's count, or in :func:`row_block_step` the count
    the update began with."""
    return _step.threads if _step is not None else torch.get_num_threads()


def take_cores() -> int:
    """:func:`block_threads`; in :func:`row_block_step`, PyTorch's own ops go to one thread from here on."""
    if _step is not None and not _step.handed_over and _step.threads > 1:
        torch.set_num_threads(1)
        _step.handed_over = True
    return block_threads()


def map_over_threads(fn: Callable[[Sequence[T]], R], items: Sequence[T]) -> list[R]:
    """``[fn(share) for share in shares]`` for contiguous shares of ``items``, the shares computed at once.

    There is one share per thread inside a :func:`row_block_step` whose row blocks took the cores, where
    PyTorch's ops run on one thread in each (so the threads do not multiply), and one share, here,
    anywhere else. Each share is computed in this thread's grad mode. The shares, and hence the
    rounding of any sum of the results, depend only on the thread count.

    Example:
        >>> map_over_threads(sum, range(10))  # outside an update: one share
        [45]
    """
    shares = _shares(items, block_threads() if _step is not None and _step.handed_over else 1)
    if len(shares) <= 1:  # here, without the pool (which limits numpy's BLAS to one thread once used)
        return [fn(share) for share in shares]
    results: list[R | None] = [None] * len(shares)
    grad_enabled = torch.is_grad_enabled()

    def call(j: int) -> None:
        with torch.set_grad_enabled(grad_enabled):  # a helper thread's grad mode is its own
            results[j] = fn(shares[j])

    _POOL.run([functools.partial(call, j) for j in range(len(shares))])
    return results  # type: ignore[return-value]


def run_row_blocks(block: Callable[[int, slice], None], rows: int, threads: int) -> None:
    """``block(j, part)`` for every ``PART_ROWS`` part of block ``j`` of ``rows``, one block per thread, the
    blocks at once (the first in this thread) and each thread's parts in order.

    Example:
        >>> seen = []
        >>> run_row_blocks(lambda j, part: seen.append((j, part.start, part.stop)), 3000, 2)
        >>> sorted(seen)
        [(0, 0, 1024), (0, 1024, 1500), (1, 1500, 2524), (1, 2524, 3000)]
    """
    def take(j: int, rows: slice) -> None:
        for part in _parts(rows):
            block(j, part)

    _POOL.run([functools.partial(take, j, rows) for j, rows in enumerate(_blocks(rows, threads))])


def first_parts(rows: int, threads: int) -> set[int]:
    """Where :func:`run_row_blocks`'s non-empty blocks of ``rows`` begin: a part that starts there is its
    block's first, whose gradients a :class:`LayerGradients` with ``first`` writes instead of adding.

    Example:
        >>> sorted(first_parts(3000, 2)), sorted(first_parts(1, 2))
        ([0, 1500], [0])
    """
    return {rows.start for rows in _blocks(rows, threads) if rows.stop > rows.start}


def forward_layers(x: Array, weights: Sequence[Array], biases: Sequence[Array], outs: Sequence[Array], *,
                   ar: type[_Float32] | None = None) -> None:
    """Rows ``x`` through one network's layers (``weights[i]`` ``[in, out]``, ``biases[i]`` broadcast to a row),
    each layer's output into ``outs[i]``, a ReLU on every one but the last; float32 numpy arrays, or
    ``ar``'s arithmetic."""
    ar = ar or _Float32
    h, last = x, len(weights) - 1
    for i, (weight, bias, out) in enumerate(zip(weights, biases, outs, strict=True)):
        ar.affine(h, weight, bias, out)
        if i < last:
            ar.relu_(out)
        h = out


@dataclasses.dataclass
class LayerGradients:
    """Where :func:`backward_layers` adds a network's parameter gradients: each weight's, in the weight's own
    layout (a stack member's ``[in, out]`` with ``stacked``, ``nn.Linear``'s ``[out, in]`` without), each bias's
    (``[1, out]`` or ``[out]``), and a buffer per layer for its weight product before it is added (``None``:
    a new one). With ``first`` the rows are the first these sums see: each gradient is written into them
    (whatever they held), with no buffer and no addition."""

    weights: Sequence[Array]
    biases: Sequence[Array]
    stacked: bool
    products: Sequence[Array | None]
    first: bool = False


def backward_layers(g: Array, inputs: Sequence[Array], weights: Sequence[Array], *, sums: LayerGradients | None,
                    input_weight: Array | None = None, out: Array | None = None, ar: type[_Float32] | None = None
                    ) -> Array | None:
    """Back from ``g``, the gradient of a network's output on some rows, through its layers (as
    :func:`forward_layers` ran them).

    ``inputs[i]`` is layer ``i``'s input on those rows (the network's input, then the hidden ReLUs'
    outputs) and ``weights[i]`` its weight as ``[out, in]``. The parameter gradients are added into ``sums``
    (none are computed where it is ``None``). With ``input_weight`` (the first layer's ``[out, in]`` weight,
    or some of its input columns) the gradient of those inputs is returned, into ``out`` where given.
    Float32 numpy arrays, or ``ar``'s arithmetic, as in :func:`forward_layers`.
    """
    ar = ar or _Float32
    for i in range(len(weights) - 1, -1, -1):
        inp = inputs[i]
        if sums is not None:
            if sums.first:
                ar.column_sums(g, out=sums.biases[i])
            else:
                sums.biases[i] += ar.column_sums(g).reshape(sums.biases[i].shape)
        g_operand = ar.rounded(g)  # bfloat16 products: g rounded once for both of them
        if sums is not None:  # ``inp``, the saved input or activation, is an operand already
            a, b = (inp.T, g_operand) if sums.stacked else (g_operand.T, inp)
            if sums.first:
                ar.matmul(a, b, out=sums.weights[i])
            else:
                sums.weights[i] += ar.matmul(a, b, out=sums.products[i])
        if i > 0:  # the ReLU's backward: its output is this layer's input
            g = ar.relu_backward(_times_weight(ar, g_operand, weights[i]), inp)
        elif input_weight is not None:
            return _times_weight(ar, g_operand, input_weight, out=out)
    return None


def _shares(items: Sequence[T], parts: int) -> list[Sequence[T]]:
    """``items`` in at most ``parts`` contiguous, non-empty shares of near-equal length (:func:`_blocks`)."""
    return [items[share] for share in _blocks(len(items), parts) if share.stop > share.start]


def linear_layers(net: nn.Module) -> list[nn.Linear] | None:
    """The linear layers of a Linear-ReLU-...-Linear stack, or ``None`` for any other network."""
    modules = list(net.children()) if isinstance(net, nn.Sequential) else [net]
    linears, relus = modules[0::2], modules[1::2]
    if (not linears or not all(isinstance(m, nn.Linear) and m.bias is not None for m in linears)
            or len(relus) != len(linears) - 1 or not all(isinstance(m, nn.ReLU) for m in relus)):
        return None
    return linears


class _Float32:
    """float32 products on numpy's one-thread BLAS, on numpy views of the tensors (no copies)."""

    @staticmethod
    def array(t: torch.Tensor) -> np.ndarray:
        return t.detach().numpy()

    operand = array  # a weight as the products read it
    bias = array  # a bias as :meth:`affine` adds it
    activations = torch.float32  # the layers' outputs

    @staticmethod
    def result(a: torch.Tensor) -> torch.Tensor:
        """The last layer's output as the network returns it (float32)."""
        return a

    @staticmethod
    def rounded(a: Array) -> Array:
        """``a`` (a tensor or its numpy view) as a product's operand."""
        return a

    @staticmethod
    def tensor(a: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(a)

    @staticmethod
    def zeros(*shape: int) -> np.ndarray:
        return np.zeros(shape, np.float32)

    @staticmethod
    def empty(*shape: int) -> np.ndarray:
        return np.empty(shape, np.float32)

    product_buffer = empty  # where a product that is summed goes first (numpy's ``out=``)

    @staticmethod
    def swap_last(a: np.ndarray) -> np.ndarray:
        return a.transpose(0, 2, 1)

    @staticmethod
    def matmul(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        return np.matmul(a, b, out=out)

    @staticmethod
    def multiply(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        return np.multiply(a, b, out=out)

    @staticmethod
    def affine(inp: np.ndarray, weight: np.ndarray, bias: np.ndarray, out: np.ndarray) -> None:
        np.matmul(inp, weight, out=out)
        out += bias

    @staticmethod
    def relu_(h: np.ndarray) -> None:
        np.maximum(h, _zeros(*h.shape), out=h)  # against a scalar 0 it took 7x as long

    @staticmethod
    def relu_backward(g: np.ndarray, output: np.ndarray) -> np.ndarray:
        """The ReLU's backward, given its ``output``: ``g`` where it is positive, else 0 (in place)."""
        g *= output > 0.0
        return g

    @staticmethod
    def column_sums(g: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``g``'s sum over rows, in float32 (a bias's gradient), into ``out`` (``[out]`` or ``[1, out]``) where
        given: one product with a row of ones, twice as fast as numpy's ``sum`` over a ``[640, 256]`` block."""
        ones = _ones(g.shape[0])
        return np.matmul(ones if out is None or out.ndim == 1 else ones[None], g, out=out)

    @staticmethod
    def scope() -> contextlib.AbstractContextManager:
        return contextlib.nullcontext()


class _BFloat16(_Float32):
    """bfloat16 products on PyTorch's oneDNN kernels, one thread each, in the forward as autocast computes
    them: each layer's output is ``bf16(x @ W + b)``, the bfloat16 bias added to the product in float32 and
    the sum rounded once. In the backward, the gradients' products are bfloat16 and their sums float32."""

    activations = torch.bfloat16

    @staticmethod
    def array(t: torch.Tensor) -> torch.Tensor:
        return t.detach()

    @staticmethod
    def operand(t: torch.Tensor) -> torch.Tensor:
        return t.detach().to(torch.bfloat16)

    bias = operand

    @staticmethod
    def result(a: torch.Tensor) -> torch.Tensor:
        return a.float()

    @staticmethod
    def rounded(a: torch.Tensor) -> torch.Tensor:
        return a.to(torch.bfloat16)

    @staticmethod
    def tensor(a: torch.Tensor) -> torch.Tensor:
        return a

    @staticmethod
    def zeros(*shape: int) -> torch.Tensor:
        return torch.zeros(shape, dtype=torch.float32)

    @staticmethod
    def empty(*shape: int) -> torch.Tensor:
        return torch.empty(shape, dtype=torch.float32)

    @staticmethod
    def product_buffer(*shape: int) -> None:  # oneDNN's products come in new bfloat16 tensors
        return None

    @staticmethod
    def swap_last(a: torch.Tensor) -> torch.Tensor:
        return a.transpose(1, 2)

    @staticmethod
    def matmul(a: torch.Tensor, b: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        product = torch.mm(a, b)  # of bfloat16 operands, in bfloat16 as oneDNN returns it
        return product if out is None else out.copy_(product)

    @staticmethod
    def multiply(a: torch.Tensor, b: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        return torch.mul(a, b, out=out)

    @staticmethod
    def affine(inp: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, out: torch.Tensor) -> None:
        torch.addmm(bias, inp, weight, out=out)

    @staticmethod
    def relu_(h: torch.Tensor) -> None:
        h.clamp_(min=0.0)

    @staticmethod
    def relu_backward(g: torch.Tensor, output: torch.Tensor) -> torch.Tensor:
        return torch.ops.aten.threshold_backward(g, output, 0.0)  # ``g *= output > 0`` took 8x as long

    @staticmethod
    def column_sums(g: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        sums = g.sum(0, dtype=torch.float32)
        return sums if out is None else out.view(-1).copy_(sums)

    @staticmethod
    def scope() -> contextlib.AbstractContextManager:
        """PyTorch on one thread while the blocks run (inside :func:`row_block_step` it already is): each
        block's products are PyTorch ops, and a helper's OpenMP thread count is fixed by its first op."""
        return torch_threads(1)


_ARITHMETIC = {torch.float32: _Float32, torch.bfloat16: _BFloat16}


def _arithmetic(products: torch.dtype) -> type[_Float32]:
    """The blocks' arithmetic for products in ``products``; a dtype they do not have is refused."""
    if products not in _ARITHMETIC:
        raise ValueError(f"products={products}: expected torch.float32 or torch.bfloat16")
    return _ARITHMETIC[products]


class _RowBlocksMLP(torch.autograd.Function):
    """The MLP of ``params``: ``nn.Linear``'s ``[out, in]`` weights and ``[out]`` biases (``stacked=False``),
    or ``[K, in, out]`` and ``[K, 1, out]`` stacks of ``K`` members (``stacked=True``); its products in
    ``arithmetic`` (:class:`_Float32` or :class:`_BFloat16`)."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, threads: int, stacked: bool, arithmetic: type[_Float32],
                *params: torch.Tensor) -> torch.Tensor:
        ar = arithmetic
        weights = [ar.operand(w if stacked else w.T[None]) for w in params[0::2]]  # [K, in, out]
        biases = [_members(ar.bias(b), stacked) for b in params[1::2]]
        members = weights[0].shape[0]
        shapes = [(*([members] if stacked else []), x.shape[0], w.shape[2]) for w in weights]
        hidden = _WORKSPACE.empty if any(ctx.needs_input_grad) else _empty  # training keeps its pages
        outputs = [*(hidden(*shape, dtype=ar.activations) for shape in shapes[:-1]),
                   _empty(*shapes[-1], dtype=ar.activations)]
        out_arrays = [_members(ar.array(o), stacked) for o in outputs]
        x_operand = ar.rounded(x.detach())  # rounded once, for the first layer's products both ways
        x_array = ar.array(x_operand)

        def block(_: int, part: slice) -> None:
            for k in range(members):
                forward_layers(x_array[part], [w[k] for w in weights], [b[k] for b in biases],
                               [out[k, part] for out in out_arrays], ar=ar)

        with ar.scope():
            run_row_blocks(block, x.shape[0], threads)
        ctx.threads, ctx.stacked, ctx.arithmetic = threads, stacked, ar
        ctx.save_for_backward(x_operand, *outputs[:-1], *params[0::2])
        return ar.result(outputs[-1])

    @staticmethod
    @once_differentiable  # the blocks' products build no graph: a second derivative is refused, not wrong
    def backward(ctx, grad_output: torch.Tensor):
        stacked, layers, ar = ctx.stacked, len(ctx.saved_tensors) // 2, ctx.arithmetic
        x_array = ar.array(ctx.saved_tensors[0])
        activations = [_members(ar.array(t), stacked) for t in ctx.saved_tensors[1:layers]]  # the ReLUs' outputs
        own = [ar.operand(w) for w in ctx.saved_tensors[layers:]]  # each weight in its own layout
        weights = [ar.swap_last(w) if stacked else w[None] for w in own]  # [K, out, in]
        grad = _members(ar.array(grad_output.contiguous()), stacked)
        members, blocks = grad.shape[0], _blocks(grad.shape[1], ctx.threads)
        want_params = any(ctx.needs_input_grad[4:])
        first = first_parts(grad.shape[1], ctx.threads)
        sums = ar.empty if len(first) == len(blocks) else ar.zeros  # a block's first part writes its sums
        grad_weights = [sums(len(blocks), *w.shape) for w in own] if want_params else []
        grad_biases = [sums(len(blocks), members, w.shape[1]) for w in weights] if want_params else []
        grad_x = ar.empty(members, *x_array.shape) if ctx.needs_input_grad[0] else None
        products = [[ar.product_buffer(*w.shape[-2:]) for w in own] if len(_parts(rows)) > 1 else [None] * len(own)
                    for rows in blocks]  # where a block's later parts' weight products go before they are added

        def block(j: int, part: slice) -> None:
            for k in range(members):
                sums = LayerGradients(weights=[g[j, k] if stacked else g[j] for g in grad_weights],
                                      biases=[g[j, k] for g in grad_biases], stacked=stacked,
                                      products=products[j], first=part.start in first) if want_params else None
                backward_layers(grad[k, part], [x_array[part], *(a[k, part] for a in activations)],
                                [w[k] for w in weights], sums=sums,
                                input_weight=weights[0][k] if grad_x is not None else None,
                                out=None if grad_x is None else grad_x[k, part], ar=ar)

        with ar.scope():
            run_row_blocks(block, grad.shape[1], ctx.threads)
        grads: list[torch.Tensor | None] = [None] * (2 * layers)
        if want_params:
            bias_grads = [g.sum(0)[:, None] if stacked else g.sum(0)[0] for g in grad_biases]
            grads = [ar.tensor(g) for pair in zip((g.sum(0) for g in grad_weights), bias_grads, strict=True)
                     for g in pair]
        x_grad = None if grad_x is None else ar.tensor(grad_x.sum(0) if members > 1 else grad_x[0])
        return x_grad, None, None, None, *grads


def _empty(*shape: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    return torch.empty(shape, dtype=dtype)


def _members(a: Array, stacked: bool) -> Array:
    """``a`` as a ``[K, ...]`` view: itself for a stack, with a leading axis of one for one network."""
    return a if stacked else a[None]


def _times_weight(ar: type[_Float32], g: Array, weight: Array, out: Array | None = None) -> Array:
    """``g @ weight`` for ``g`` ``[rows, out]`` and ``weight`` ``[out, in]``; a one-wide output (a critic's
    last layer) as the outer product it is, which BLAS's ``K = 1`` product ran 20x slower, to the same bits."""
    if weight.shape[0] == 1:
        return ar.multiply(g, weight, out=out)
    return ar.matmul(g, weight, out=out)


@functools.cache
def _ones(rows: int) -> np.ndarray:
    """A read-only ``[rows]`` of float32 ones."""
    ones = np.ones(rows, np.float32)
    ones.flags.writeable = False
    return ones


@functools.cache
def _zeros(rows: int, width: int) -> np.ndarray:
    """A read-only ``[rows, width]`` of zeros (numpy's ``maximum`` is vectorized only between arrays)."""
    zeros = np.zeros((rows, width), np.float32)
    zeros.flags.writeable = False
    return zeros


def _blocks(rows: int, parts: int) -> list[slice]:
    """``parts`` contiguous blocks of ``rows``, one per thread."""
    bounds = [rows * k // parts for k in range(parts + 1)]
    return [slice(lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)]


def _parts(rows: slice) -> list[slice]:
    """A thread's block in pieces of ``PART_ROWS``."""
    return [slice(lo, min(lo + PART_ROWS, rows.stop)) for lo in range(rows.start, rows.stop, PART_ROWS)]


class _ThreadPool:
    """Persistent helper threads; :meth:`run` runs the first call here and the others on helpers.

    A forked child starts with no helpers (threads do not survive a fork) and makes its own.
    """

    def __init__(self) -> None:
        self._helpers: list[tuple[queue.SimpleQueue, queue.SimpleQueue]] = []
        self._lock = threading.Lock()
        self._blas_limit = None
        os.register_at_fork(after_in_child=self._forget_helpers)

    def _forget_helpers(self) -> None:
        self._helpers, self._lock = [], threading.Lock()

    def run(self, calls: Sequence[Callable[[], None]]) -> None:
        """Run ``calls`` at once, the first one here; raise the first error any of them raised."""
        with self._lock:  # one caller at a time: the helpers serve one set of blocks
            if self._blas_limit is None:
                self._blas_limit = threadpool_limits(1, user_api="blas")
            while len(self._helpers) < len(calls) - 1:
                self._helpers.append(self._start_helper())
            started, error = [], None
            try:
                for (jobs, done), call in zip(self._helpers, calls[1:], strict=False):
                    jobs.put(call)
                    started.append(done)
                calls[0]()
            except BaseException as err:  # the helpers' blocks are still collected first
                error = err
            for done in started:  # every started block's answer, so none is left for the next call
                while True:
                    try:
                        answer = done.get()
                        break
                    except BaseException as err:  # an interrupt while waiting: wait on, raise it after
                        error = error or err
                error = error or answer
            if error is not None:
                raise error

    @staticmethod
    def _start_helper() -> tuple[queue.SimpleQueue, queue.SimpleQueue]:
        jobs, done = queue.SimpleQueue(), queue.SimpleQueue()

        def serve() -> None:
            while True:
                call = jobs.get()
                answer = None
                try:
                    call()
                except BaseException as err:  # handed to the caller
                    answer = err
                del call  # before answering: its closure's arrays hold the caller's buffers (workspace.py)
                done.put(answer)

        threading.Thread(target=serve, name="srtd-row-block", daemon=True).start()
        return jobs, done


_POOL = _ThreadPool()
_WORKSPACE = Workspace()  # the hidden layers' outputs of training calls
