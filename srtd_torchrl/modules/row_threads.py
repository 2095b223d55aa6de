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

Calling it limits numpy's BLAS to one thread per call for the rest of the process (two threads
calling a two-thread OpenBLAS at once would share its one pool).

Example:
    >>> import torch
    >>> from srtd_torchrl.modules.mlp import make_mlp
    >>> net = make_mlp(5, 2, hidden=(8, 8))
    >>> x = torch.randn(4096, 5)
    >>> torch.allclose(mlp_over_row_blocks(net, x, min_block_rows=1024), net(x), atol=1e-5)
    True
"""

from __future__ import annotations

import functools
import os
import queue
import threading
from collections.abc import Callable, Sequence

import numpy as np
import torch
from threadpoolctl import threadpool_limits
from torch import nn
from torch.autograd.function import once_differentiable

MIN_BLOCK_ROWS = 1024  # fewer rows per thread and PyTorch's own kernels run the MLP (benchmarks/README.md)
PART_ROWS = 1024  # a thread takes its block through every layer this many rows at a time (1 MB activations)


def mlp_over_row_blocks(net: nn.Module, x: torch.Tensor, *, min_block_rows: int = MIN_BLOCK_ROWS) -> torch.Tensor:
    """``net(x)`` for ``x`` ``[rows, features]``, in row blocks on threads where that applies.

    ``net`` is a sequence of ``nn.Linear`` layers with a ReLU after each but the last (a TorchRL
    ``MLP`` from :func:`~srtd_torchrl.modules.mlp.make_mlp`). Anything else, and float32 CPU inputs
    with fewer than ``min_block_rows`` rows per thread, a float32 matmul precision other than
    ``"highest"``, or autocast, go through ``net(x)`` itself.
    """
    layers = _linear_layers(net)
    threads = torch.get_num_threads()
    if layers is None or not _applies(x, layers) or x.shape[0] < threads * min_block_rows:
        return net(x)
    params = [p for layer in layers for p in (layer.weight, layer.bias)]
    return _RowBlocksMLP.apply(x.contiguous(), threads, *params)


def _linear_layers(net: nn.Module) -> list[nn.Linear] | None:
    """The linear layers of a Linear-ReLU-...-Linear stack, or ``None`` for any other network."""
    modules = list(net.children()) if isinstance(net, nn.Sequential) else [net]
    linears, relus = modules[0::2], modules[1::2]
    if (not linears or not all(isinstance(m, nn.Linear) and m.bias is not None for m in linears)
            or len(relus) != len(linears) - 1 or not all(isinstance(m, nn.ReLU) for m in relus)):
        return None
    return linears


def _applies(x: torch.Tensor, layers: Sequence[nn.Linear]) -> bool:
    tensors = [x, *(p for layer in layers for p in (layer.weight, layer.bias))]
    return (x.dim() == 2 and all(t.device.type == "cpu" and t.dtype == torch.float32 for t in tensors)
            and torch.get_float32_matmul_precision() == "highest" and not torch.is_autocast_enabled("cpu")
            and not torch.compiler.is_compiling())


class _RowBlocksMLP(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: torch.Tensor, threads: int, *params: torch.Tensor) -> torch.Tensor:
        weights = [w.detach().numpy() for w in params[0::2]]
        biases = [b.detach().numpy() for b in params[1::2]]
        outputs = [torch.empty(x.shape[0], w.shape[0], dtype=torch.float32) for w in weights]
        inputs = [x.detach().numpy(), *(o.numpy() for o in outputs[:-1])]
        last = len(weights) - 1

        def block(rows: slice) -> None:
            for part in _parts(rows):  # every layer on PART_ROWS rows, while they are in cache
                for i, (weight, bias, out) in enumerate(zip(weights, biases, outputs, strict=True)):
                    h = out.numpy()[part]
                    np.matmul(inputs[i][part], weight.T, out=h)
                    h += bias
                    if i < last:
                        np.maximum(h, _zeros(*h.shape), out=h)  # the ReLU; against a scalar 0 it took 7x as long

        _POOL.run([lambda rows=rows: block(rows) for rows in _blocks(x.shape[0], threads)])
        ctx.threads = threads
        ctx.save_for_backward(x, *outputs[:-1], *params[0::2])
        return outputs[-1]

    @staticmethod
    @once_differentiable  # numpy's products build no graph: a second derivative is refused, not wrong
    def backward(ctx, grad_output: torch.Tensor):
        layers = len(ctx.saved_tensors) // 2
        inputs = [t.detach().numpy() for t in ctx.saved_tensors[:layers]]  # x, then the ReLUs' outputs
        weights = [w.detach().numpy() for w in ctx.saved_tensors[layers:]]
        grad = grad_output.contiguous().numpy()
        blocks = _blocks(grad.shape[0], ctx.threads)
        grad_weights = [np.zeros((len(blocks), *w.shape), np.float32) for w in weights]
        grad_biases = [np.zeros((len(blocks), w.shape[0]), np.float32) for w in weights]
        grad_x = torch.empty(inputs[0].shape, dtype=torch.float32) if ctx.needs_input_grad[0] else None

        def block(k: int, rows: slice) -> None:
            products = [np.empty(w.shape, np.float32) for w in weights]
            for part in _parts(rows):
                g = grad[part]
                for i in range(layers - 1, -1, -1):
                    grad_weights[i][k] += np.matmul(g.T, inputs[i][part], out=products[i])
                    grad_biases[i][k] += g.sum(0)
                    if i > 0:
                        g = np.matmul(g, weights[i])
                        g *= inputs[i][part] > 0.0  # the ReLU's backward: its output is this layer's input
                    elif grad_x is not None:
                        np.matmul(g, weights[0], out=grad_x.numpy()[part])

        _POOL.run([lambda k=k, rows=rows: block(k, rows) for k, rows in enumerate(blocks)])
        grads = [torch.from_numpy(g.sum(0)) for pair in zip(grad_weights, grad_biases, strict=True) for g in pair]
        return grad_x, None, *grads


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
                try:
                    call()
                    done.put(None)
                except BaseException as err:  # handed to the caller
                    done.put(err)

        threading.Thread(target=serve, name="srtd-row-block", daemon=True).start()
        return jobs, done


_POOL = _ThreadPool()
