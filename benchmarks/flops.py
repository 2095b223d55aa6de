"""Analytic FLOPs of one TD3+BC, CQL or SRTD embedding update, and this machine's matmul and memory-copy throughput.

A linear layer ``[B, i] -> [B, o]`` costs ``2 B i o`` FLOPs forward; its backward costs as much
again for the weight gradient and again for the input gradient (skipped for the first layer,
whose input is data). Elementwise work is left out: it is small beside the products and it is
what an implementation can shave off, so ``FLOPs / time`` against the measured matmul peak is
the fraction of the machine's roof a step reaches. The copy bandwidth tells how dear those
elementwise passes are: an activation of a paper-sized twin critic (``[2, 1280, 256]`` float32,
2.6 MB) is about the size of this CPU's L2 cache (2 MB per core), an update's working set of
tens of MB is far past it.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch


def linear_flops(batch: int, sizes: list[int]) -> tuple[int, int]:
    """(forward FLOPs of the whole MLP, forward FLOPs of its first layer)."""
    layers = [2 * batch * i * o for i, o in zip(sizes[:-1], sizes[1:], strict=True)]
    return sum(layers), layers[0]


def td3bc_update_flops(*, batch: int, observation_dim: int, action_dim: int, hidden: tuple[int, ...],
                       policy_delay: int = 2) -> float:
    """FLOPs of one TD3+BC update averaged over ``policy_delay`` (one actor step per delay)."""
    actor, actor_first = linear_flops(batch, [observation_dim, *hidden, action_dim])
    critic, critic_first = linear_flops(batch, [observation_dim + action_dim, *hidden, 1])
    critic_step = actor + 2 * critic + 2 * critic + 2 * (2 * critic - critic_first)  # targets, forward, backward
    actor_step = actor + critic + critic + (2 * actor - actor_first)  # pi, Q1, dQ1/da, actor backward
    return critic_step + actor_step / policy_delay


def cql_update_flops(*, batch: int, observation_dim: int, action_dim: int, hidden: tuple[int, ...],
                     num_random: int = 10) -> float:
    """FLOPs of one CQL(H) update with the policy run once per state (``FusedCQLLoss``).

    The critics score ``1 + 3 num_random`` actions per state (forward and backward), the target
    critics one; the policy runs on ``s'`` and twice on ``s`` (CQL samples, then the actor loss,
    whose backward also runs through both critics to the action).
    """
    actor, actor_first = linear_flops(batch, [observation_dim, *hidden, 2 * action_dim])
    critic, critic_first = linear_flops(batch, [observation_dim + action_dim, *hidden, 1])
    rows = 1 + 3 * num_random
    critic_step = 2 * critic + 2 * rows * (critic + 2 * critic - critic_first)  # targets; scored rows fwd + bwd
    actor_step = 3 * actor + (2 * actor - actor_first) + 2 * (2 * critic)  # pi(s'), pi(s) x2, backward; Q fwd + dQ/da
    return critic_step + actor_step


def embedding_update_flops(*, batch: int, n: int, observation_dim: int, action_dim: int, latent_dim: int,
                           skill_hidden: tuple[int, ...], task_hidden: tuple[int, ...], skill: bool = True) -> float:
    """FLOPs of one embedding pre-training update (``EmbeddingLearner``; TE when ``skill`` is false).

    Per window of ``2n`` steps: the skill encoder reads all of it, the skill decoder runs on every
    position (``2n`` rows per window), the task encoder on the ``n``-step past and ``s_t``, the task
    decoder on ``n + 1`` positions. The decoders' inputs carry the latent, which takes a gradient, so
    their first layers compute an input gradient too; the encoders' inputs are data. Each MMD prior
    term (one per latent) multiplies three ``[B, d] @ [d, B]`` distance blocks and, for the gradient,
    two ``[B, B] @ [B, d + 1]`` blocks (the weighted sums and the row sums in one product).
    """
    obs, act = observation_dim, action_dim

    def trained(rows: int, sizes: list[int], *, input_gradient: bool) -> float:
        forward, first = linear_flops(rows, sizes)
        return 3 * forward - (0 if input_gradient else first)

    total = trained(batch, [n * (obs + act + 1) + obs, *task_hidden, latent_dim], input_gradient=False)
    total += trained(batch * (n + 1), [obs + act + latent_dim, *task_hidden, obs + 1], input_gradient=True)
    mmd = 3 * 2 * batch * batch * latent_dim + 2 * 2 * batch * batch * (latent_dim + 1)
    total += mmd
    if skill:
        total += trained(batch, [2 * n * (obs + act), *skill_hidden, latent_dim], input_gradient=False)
        total += trained(batch * 2 * n, [obs + latent_dim, *skill_hidden, act], input_gradient=True)
        total += mmd
    return total


def synchronize(device: torch.device) -> None:
    """Wait for ``device``'s queued kernels (a GPU's run asynchronously; the CPU's are done on return)."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def matmul_gflops(dtype: torch.dtype, m: int, k: int, n: int, *, seconds: float = 1.0,
                  device: torch.device | str = "cpu") -> float:
    """Measured ``[m, k] @ [k, n]`` GFLOP/s on ``device`` (best of the timed blocks of ``seconds``).

    Blocks hold up to 10 products, fewer where one takes over a tenth of ``seconds``: a bfloat16
    product on a CPU without bfloat16 units (reference kernels, about 2 s for 1024³ on a 2-core
    AVX2 EPYC) is then timed once, not 13 times.
    """
    device = torch.device(device)
    a, b = torch.randn(m, k, device=device).to(dtype), torch.randn(k, n, device=device).to(dtype)
    for _ in range(3):  # warm-up (oneDNN builds its primitive on the first call)
        start = time.perf_counter()
        a @ b
        synchronize(device)
        one = time.perf_counter() - start
        if one > seconds / 10:
            break
    repetitions = max(1, min(10, int(seconds / 10 / one)))

    def products() -> None:
        for _ in range(repetitions):
            a @ b

    return best_rate(products, repetitions * 2 * m * k * n / 1e9, seconds=seconds, device=device)


def best_rate(block: Callable[[], None], amount: float, *, seconds: float, device: torch.device | str = "cpu"
              ) -> float:
    """The best ``amount`` per second over timed calls of ``block`` until ``seconds`` are spent, each call's
    queued device work awaited (a benchmark's figure: the fastest block, not the mean)."""
    device, best, spent = torch.device(device), 0.0, 0.0
    while spent < seconds:
        synchronize(device)
        start = time.perf_counter()
        block()
        synchronize(device)
        elapsed = time.perf_counter() - start
        spent += elapsed
        best = max(best, amount / elapsed)
    return best


NUMPY_MATMUL = """
import json, sys, time
import numpy as np
m, k, n, seconds = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
a, b = np.random.randn(m, k).astype(np.float32), np.random.randn(k, n).astype(np.float32)
out = np.empty((m, n), np.float32)
np.matmul(a, b, out=out)
best, spent = 0.0, 0.0
while spent < seconds:
    start = time.perf_counter()
    for _ in range(10):
        np.matmul(a, b, out=out)
    elapsed = time.perf_counter() - start
    spent += elapsed
    best = max(best, 10 * 2 * m * k * n / elapsed / 1e9)
blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
from threadpoolctl import threadpool_info  # the kernels it picked (OPENBLAS_CORETYPE can force other ones)
kernels = next((i["architecture"] for i in threadpool_info() if i["user_api"] == "blas" and i.get("architecture")), "")
name = f"{blas.get('name')} {blas.get('version')}" + (f" ({kernels})" if kernels else "")
print(json.dumps({"gflops": best, "blas": name}))
"""


def onednn_matmul_gflops(m: int, k: int, n: int, *, seconds: float = 1.0) -> float | None:
    """Measured float32 ``[m, k] @ [k, n]`` GFLOP/s through PyTorch's oneDNN linear
    (``torch.ops.mkldnn._linear_pointwise``, the kernel Inductor fuses epilogues into) on PyTorch's
    threads, best of the timed blocks of ``seconds``; ``None`` where this PyTorch has no oneDNN.

    PyTorch's own fp32 ``mm`` is MKL's, which on an AMD CPU runs at a fraction of what oneDNN's kernels
    reach there: on the Zen 5 EPYC of ``benchmarks/README.md`` under the environment's
    ``OPENBLAS_CORETYPE=Haswell``, oneDNN ran the layer shape 1.9x faster than numpy's OpenBLAS.
    """
    op = getattr(torch.ops.mkldnn, "_linear_pointwise", None) if torch.backends.mkldnn.is_available() else None
    if op is None:
        return None
    a, weight = torch.randn(m, k), torch.randn(n, k)  # nn.Linear's [out, in]

    def products(repetitions: int = 10) -> None:
        for _ in range(repetitions):
            op(a, weight, None, "none", [None], "")

    products(3)  # warm-up: oneDNN builds its primitive on the first call
    return best_rate(products, 10 * 2 * m * k * n / 1e9, seconds=seconds)


def numpy_matmul_gflops(m: int, k: int, n: int, *, threads: int, seconds: float = 1.0) -> dict[str, float | str]:
    """``{"gflops", "blas"}``: float32 ``[m, k] @ [k, n]`` through numpy's BLAS (OpenBLAS in its wheels; ``blas``
    names it and the kernels it runs, ``scipy-openblas 0.3.31 (SkylakeX)``, which doubled a step's speed on a
    Zen 5 against the ``Haswell`` ones an environment forced) on
    ``threads`` threads, in a child process, so that its thread pool never shares the cores with the caller's."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads),
           "OMP_NUM_THREADS": str(threads)}
    done = subprocess.run([sys.executable, "-c", NUMPY_MATMUL, str(m), str(k), str(n), str(seconds)], env=env,
                          capture_output=True, text=True, check=True, timeout=60 + 10 * seconds)
    return json.loads(done.stdout)


def cpu_fp32_roof_parts(m: int, k: int, n: int, *, threads: int, seconds: float = 1.0) -> dict[str, float]:
    """The float32 ``[m, k] @ [k, n]`` GFLOP/s of each library this process can multiply with on a CPU:
    PyTorch's own product (MKL's), numpy's BLAS (which the row blocks call) and oneDNN's linear where
    PyTorch has it. A CPU row's roof is the fastest of them, so that no library's slower kernels on
    one CPU flatter a step that uses another's.

    Example:
        >>> sorted(cpu_fp32_roof_parts(64, 32, 16, threads=1, seconds=0.01))
        ['numpy', 'onednn', 'torch']
    """
    parts = {"torch": matmul_gflops(torch.float32, m, k, n, seconds=seconds),
             "numpy": numpy_matmul_gflops(m, k, n, threads=threads, seconds=seconds)["gflops"]}
    onednn = onednn_matmul_gflops(m, k, n, seconds=seconds)
    if onednn is not None:
        parts["onednn"] = onednn
    return parts


def copy_gbps(megabytes: float, *, seconds: float = 0.5, device: torch.device | str = "cpu") -> float:
    """Measured GB/s (bytes read plus written) of copying a ``megabytes``-sized float32 buffer on ``device``,
    best repetition."""
    device = torch.device(device)
    source = torch.randn(int(megabytes * 2**20) // 4, device=device)
    target = torch.empty_like(source)
    def copies(repetitions: int = 5) -> None:
        for _ in range(repetitions):
            target.copy_(source)

    copies(3)
    return best_rate(copies, 5 * 2 * source.nbytes / 1e9, seconds=seconds, device=device)


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The CPU's model name with its family, model and stepping (Linux's ``/proc/cpuinfo``), else
    what :mod:`platform` knows of it.

    Virtual machines often show a bare name ("AMD EPYC") for CPUs of different generations (Zen 2
    is family 23, Zen 3 family 25), whose speeds differ by 2x; the numbers tell them apart.
    """
    fields: dict[str, str] = {}
    for line in cpuinfo.read_text().splitlines() if cpuinfo.exists() else []:
        if not line.strip():
            break  # the first processor's block is enough
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    name = fields.get("model name") or platform.processor() or platform.machine()
    numbers = [f"{key} {fields[key]}" for key in ("cpu family", "model", "stepping") if key in fields]
    return f"{name} ({', '.join(numbers)})" if numbers else name
