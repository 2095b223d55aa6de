"""What the row blocks would gain from running without the GIL: a critic-shaped MLP, forward and backward.

The package's row blocks (``srtd_torchrl/modules/row_threads.py``) are Python loops over numpy: each
thread takes its rows through every layer, and each of its calls takes the GIL back after its kernel.
This benchmark runs one critic-shaped MLP (the fused TD3+BC critic's member: 53 inputs, three ReLU
layers of 256, one output) at the paper's batch of 1280 rows three ways on the same two threads of the
package's pool:

* the package's :func:`~srtd_torchrl.modules.row_threads.mlp_over_row_blocks` and its backward (in a
  :func:`~srtd_torchrl.modules.row_threads.row_block_step`, as training runs it), an autograd
  ``Function`` that makes its buffers on every call;
* the same arithmetic as numpy calls in Python loops, on buffers made once;
* Numba functions compiled with ``nogil=True`` that run each block's whole forward or backward without
  the GIL (``np.dot`` on SciPy's OpenBLAS, the bias, ReLU and masks in fused loops), on the same buffers.

The second against the third is what the GIL costs; the first against the second is the ``Function`` and
its buffers. It first checks that each gives the package's output, input gradient and weight gradients,
then times them in rounds (each way first in turn), prints a table and writes
``benchmarks/results/nogil-blocks-<date>.json``.

Numba is not one of the package's dependencies: ``pip install numba`` first.

    python benchmarks/nogil_blocks.py --rounds 6 --seconds 2
    python benchmarks/nogil_blocks.py --members 2  # the twin critics, as the fused TD3+BC step calls them
"""

from __future__ import annotations

import srtd_torchrl  # noqa: F401  (first: the package's OpenMP wait policy, as training has it, before torch loads)

# isort: split
import argparse
import datetime
import functools
import json
import os
import shlex
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
from flops import cpu_model
from threadpoolctl import threadpool_limits
from throughput import RESULTS

from srtd_torchrl.modules import EnsembleMLP, row_threads
from srtd_torchrl.modules.mlp import make_mlp
from srtd_torchrl.versions import package_versions

try:
    import numba
except ImportError:  # pragma: no cover - the benchmark's one optional dependency
    sys.exit("nogil_blocks.py needs numba: pip install numba")

PACKAGE = "the package's blocks (autograd Function, its own buffers)"
PYTHON_LOOPS = "numpy calls in Python loops, buffers made once"
NUMBA = "Numba nogil, buffers made once"
INPUTS, HIDDEN, ROWS = 53, 256, 1280  # the TD3+BC critic's input (obs 39 + one-hot 10 + action 4), the paper's batch


@numba.njit(nogil=True, cache=True)
def _layer_relu(inp, weight_t, bias, out):  # pragma: no cover - compiled
    """``out = relu(inp @ weight_t + bias)``."""
    np.dot(inp, weight_t, out)
    for r in range(out.shape[0]):
        for c in range(out.shape[1]):
            v = out[r, c] + bias[c]
            out[r, c] = v if v > 0.0 else 0.0


@numba.njit(nogil=True, cache=True)
def _forward(x, w0t, b0, w1t, b1, w2t, b2, w3t, b3, h0, h1, h2, y):  # pragma: no cover - compiled
    """One block's forward; ``h0``-``h2`` keep the ReLUs' outputs."""
    _layer_relu(x, w0t, b0, h0)
    _layer_relu(h0, w1t, b1, h1)
    _layer_relu(h1, w2t, b2, h2)
    np.dot(h2, w3t, y)
    for r in range(y.shape[0]):
        y[r, 0] += b3[0]


@numba.njit(nogil=True, cache=True)
def _layer_backward(g, inp, weight, grad_weight, grad_bias, below):  # pragma: no cover - compiled
    """A hidden layer's weight and bias gradients, and ``below``: the gradient at its input's ReLU."""
    for r in range(g.shape[0]):
        for c in range(g.shape[1]):
            grad_bias[c] += g[r, c]
    np.dot(g.T, inp, grad_weight)
    np.dot(g, weight, below)
    for r in range(below.shape[0]):
        for c in range(below.shape[1]):
            if inp[r, c] <= 0.0:
                below[r, c] = 0.0


@numba.njit(nogil=True, cache=True)
def _backward(g, x, h0, h1, h2, w0, w1, w2, w3, gw0, gb0, gw1, gb1, gw2, gb2, gw3, gb3, grad_x, s0, s1, s2
              ):  # pragma: no cover - compiled
    """One block's share of every weight and bias gradient, and its rows of ``grad_x``."""
    for r in range(g.shape[0]):
        gb3[0] += g[r, 0]
    np.dot(g.T, h2, gw3)
    for r in range(g.shape[0]):  # the one-wide layer's input gradient as the outer product it is
        for c in range(s2.shape[1]):
            s2[r, c] = g[r, 0] * w3[0, c] if h2[r, c] > 0.0 else 0.0
    _layer_backward(s2, h1, w2, gw2, gb2, s1)
    _layer_backward(s1, h0, w1, gw1, gb1, s0)
    for r in range(s0.shape[0]):
        for c in range(s0.shape[1]):
            gb0[c] += s0[r, c]
    np.dot(s0.T, x, gw0)
    np.dot(s0, w0, grad_x)


def _forward_numpy(x, w0t, b0, w1t, b1, w2t, b2, w3t, b3, h0, h1, h2, y) -> None:
    """:func:`_forward` as the package's blocks compute it: numpy calls in a Python loop, each taking the GIL back."""
    for inp, weight_t, bias, out in ((x, w0t, b0, h0), (h0, w1t, b1, h1), (h1, w2t, b2, h2)):
        np.matmul(inp, weight_t, out=out)
        out += bias
        np.maximum(out, row_threads._zeros(*out.shape), out=out)
    np.matmul(h2, w3t, out=y)
    y += b3


def _backward_numpy(g, x, h0, h1, h2, w0, w1, w2, w3, gw0, gb0, gw1, gb1, gw2, gb2, gw3, gb3, grad_x, s0, s1, s2
                    ) -> None:
    """:func:`_backward` as the package's blocks compute it (numpy calls in a Python loop)."""
    gb3 += g.sum(0)
    np.matmul(g.T, h2, out=gw3)
    np.multiply(g, w3, out=s2)
    s2 *= h2 > 0.0
    for below_g, inp, weight, grad_weight, grad_bias, below in ((s2, h1, w2, gw2, gb2, s1), (s1, h0, w1, gw1, gb1, s0)):
        grad_bias += below_g.sum(0)
        np.matmul(below_g.T, inp, out=grad_weight)
        np.matmul(below_g, weight, out=below)
        below *= inp > 0.0
    gb0 += s0.sum(0)
    np.matmul(s0.T, x, out=gw0)
    np.matmul(s0, w0, out=grad_x)


class NogilBlocks:
    """``members`` MLPs of 4 layers in two row blocks on the package's pool, on buffers made once; each block's
    forward and backward one call per member of ``kernels`` (Numba's ``nogil`` functions, or the same
    arithmetic as numpy calls in Python loops). ``weights[k]`` and ``biases[k]`` are member ``k``'s in
    ``nn.Linear``'s layout (``[out, in]``, ``[out]``)."""

    def __init__(self, weights: list[list[np.ndarray]], biases: list[list[np.ndarray]], rows: int,
                 kernels: tuple = (_forward, _backward)) -> None:
        self.forward_kernel, self.backward_kernel = kernels
        self.weights, self.biases, members = weights, biases, len(weights)
        self.blocks = [slice(0, rows // 2), slice(rows // 2, rows)]
        self.hidden = [[np.empty((rows, HIDDEN), np.float32) for _ in range(3)] for _ in range(members)]
        self.scratch = [[np.empty((rows, HIDDEN), np.float32) for _ in range(3)] for _ in range(members)]
        self.y = np.empty((members, rows, 1), np.float32)
        self.grad_x = np.empty((members, rows, INPUTS), np.float32)
        self.grad_weights = [[[np.empty(w.shape, np.float32) for w in self.weights[k]] for k in range(members)]
                             for _ in self.blocks]
        self.grad_biases = [[[np.zeros(b.shape, np.float32) for b in self.biases[k]] for k in range(members)]
                            for _ in self.blocks]

    def step(self, x: np.ndarray, g: np.ndarray) -> list[list[np.ndarray]]:
        """Outputs into ``self.y``, each member's input gradient into ``self.grad_x``; returns each member's
        weight gradients (``[out, in]``) for the gradient ``g`` (``[members, rows, 1]``) of the outputs."""
        def forward(rows: slice) -> None:
            for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
                self.forward_kernel(x[rows], w[0].T, b[0], w[1].T, b[1], w[2].T, b[2], w[3].T, b[3],
                         *(h[rows] for h in self.hidden[k]), self.y[k, rows])

        def backward(j: int, rows: slice) -> None:
            for k, w in enumerate(self.weights):
                for grad in self.grad_biases[j][k]:
                    grad[:] = 0.0
                pairs = [t for pair in zip(self.grad_weights[j][k], self.grad_biases[j][k], strict=True) for t in pair]
                self.backward_kernel(g[k, rows], x[rows], *(h[rows] for h in self.hidden[k]), *w, *pairs,
                                     self.grad_x[k, rows], *(s[rows] for s in self.scratch[k]))

        row_threads._POOL.run([lambda rows=rows: forward(rows) for rows in self.blocks])
        row_threads._POOL.run([lambda j=j, rows=rows: backward(j, rows) for j, rows in enumerate(self.blocks)])
        return [[a + b for a, b in zip(*(grads[k] for grads in self.grad_weights), strict=True)]
                for k in range(len(self.weights))]


def package_network(members: int) -> tuple[torch.nn.Module, list[list[np.ndarray]], list[list[np.ndarray]]]:
    """The network the package runs (an MLP, or an ``EnsembleMLP`` of ``members``), and each member's
    weights and biases in ``nn.Linear``'s layout, as views of its parameters."""
    if members == 1:
        net = make_mlp(INPUTS, 1, hidden=(HIDDEN,) * 3)
        layers = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
        return (net, [[layer.weight.detach().numpy() for layer in layers]],
                [[layer.bias.detach().numpy() for layer in layers]])
    net = EnsembleMLP(members=members, in_features=INPUTS, out_features=1, hidden=(HIDDEN,) * 3, row_blocks=True)
    weights = [[w.detach().numpy()[k].T for w in net.weights] for k in range(members)]
    biases = [[b.detach().numpy()[k, 0] for b in net.biases] for k in range(members)]
    return net, weights, biases


def weight_grads(net: torch.nn.Module, members: int) -> list[list[np.ndarray]]:
    """The package's weight gradients per member, in ``nn.Linear``'s layout."""
    if members == 1:
        return [[m.weight.grad.numpy() for m in net.modules() if isinstance(m, torch.nn.Linear)]]
    return [[w.grad.numpy()[k].T for w in net.weights] for k in range(members)]


def largest_differences(blocks: NogilBlocks, net: torch.nn.Module, members: int, x: torch.Tensor, y: torch.Tensor,
                        g: torch.Tensor) -> dict[str, float]:
    """The largest differences between ``blocks``' output and gradients and the package's (``y``, the gradients
    on ``x`` and ``net``); exits where one exceeds float32 rounding."""
    grads = blocks.step(x.detach().numpy(), g.numpy())  # Numba's first call compiles, and loads SciPy's OpenBLAS
    threadpool_limits(1, user_api="blas")  # SciPy's OpenBLAS too: one thread per block, as the package's
    differences = {"output": float(np.abs(blocks.y - y.detach().numpy()).max()),
                   "input_grad": float(np.abs(blocks.grad_x.sum(0) - x.grad.numpy()).max()),
                   "weight_grads": max(float(np.abs(a - b).max()) for mine, theirs in
                                       zip(grads, weight_grads(net, members), strict=True)
                                       for a, b in zip(mine, theirs, strict=True))}
    scale = max(float(y.detach().abs().max()), float(x.grad.abs().max()))
    if max(differences.values()) > 1e-5 * scale:
        sys.exit(f"{blocks.forward_kernel.__name__} disagrees with the package's blocks: largest differences "
                 f"{differences}")
    return differences


def ms_per_step(step, seconds: float) -> float:
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step()
        n += 1
    return (time.perf_counter() - start) / n * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=6, help="alternate rounds (median reported)")
    parser.add_argument("--seconds", type=float, default=2.0, help="timed seconds per way per round")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    parser.add_argument("--members", type=int, default=1, help="1: an MLP; 2: the twin critics' EnsembleMLP")
    args = parser.parse_args()
    torch.set_num_threads(2)
    torch.manual_seed(0)
    net, weights, biases = package_network(args.members)
    x = torch.randn(ROWS, INPUTS, requires_grad=True)
    g = torch.randn(args.members, ROWS, 1)
    raw = {PYTHON_LOOPS: NogilBlocks(weights, biases, ROWS, kernels=(_forward_numpy, _backward_numpy)),
           NUMBA: NogilBlocks(weights, biases, ROWS)}

    def package_step() -> torch.Tensor:
        net.zero_grad(set_to_none=True)
        x.grad = None
        with row_threads.row_block_step():
            y = net(x) if args.members > 1 else row_threads.mlp_over_row_blocks(net, x)[None]
            y.backward(g)
        return y

    if args.members > 1 and not row_threads.row_blocks_apply(x, list(net.parameters())):
        sys.exit("the package's ensemble would not run in row blocks here")
    y = package_step()
    differences = {name: largest_differences(blocks, net, args.members, x, y, g) for name, blocks in raw.items()}
    ways = {PACKAGE: package_step, **{name: functools.partial(blocks.step, x.detach().numpy(), g.numpy())
                                      for name, blocks in raw.items()}}
    times: dict[str, list[float]] = {name: [] for name in ways}
    for r in range(args.rounds):
        order = list(ways)[r % len(ways):] + list(ways)[:r % len(ways)]  # each way first in turn
        for name in order:
            times[name].append(ms_per_step(ways[name], args.seconds))
        print(f"round {r + 1}/{args.rounds}: " + ", ".join(f"{k} {v[-1]:.2f} ms" for k, v in times.items()), flush=True)
    base = times[PACKAGE]
    print("\n| way | ms per forward and backward, median | range | speed-up over the package (median of rounds) |"
          "\n|---|---|---|---|")
    for name, values in times.items():
        ratios = [b / v for b, v in zip(base, values, strict=True)]
        print(f"| {name} | {statistics.median(values):.2f} | {min(values):.2f}-{max(values):.2f} | "
              f"{statistics.median(ratios):.2f}x |")
    stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    report = {"command": "python benchmarks/nogil_blocks.py " + shlex.join(sys.argv[1:]), "date": stamp,
              "cpu": cpu_model(), "cpu_count": os.cpu_count(), "rows": ROWS, "inputs": INPUTS, "hidden": HIDDEN,
              "members": args.members,
              "ms_per_step": times, "largest_differences": differences, "numba": numba.__version__,
              "package_versions": package_versions()}
    args.output_dir.mkdir(parents=True, exist_ok=True)
    out = args.output_dir / f"nogil-blocks-{stamp}.json"
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(report, indent=2))
    tmp.replace(out)
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
