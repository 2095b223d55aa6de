"""Training throughput: the project's steps beside plain-PyTorch and bare-TorchRL references.

Every project row is built from its real ``conf/method`` entry at ``scale=paper`` (appendix
networks, batch 1280; SRTD pre-training 2048) and timed on a synthetic MT10-shaped source (obs
39, act 4, 10 tasks, random relabelled rewards for CDS) with sampling from the project's replay
buffer inside the loop, as in training. The references: ``plain_td3bc`` / ``plain_cql`` (TD3+BC
and CQL hand-written in plain PyTorch, ``plain_td3bc.py`` / ``plain_cql.py``) and
``td3bc_torchrl`` / ``cql_torchrl`` (the straightforward loop over TorchRL's ``TD3BCLoss`` /
``CQLLoss``; ``softmod_td3bc_torchrl`` / ``softmod_torchrl`` run them with Soft-Mod networks);
each row's ratio is against the TorchRL loop of its family (SRTD pre-training's, against the same step
with its row blocks left to PyTorch's kernels, ``srtd_pretrain:torch-rows``). ``td3bc:autograd`` is the fused
TD3+BC step with autograd's gradients through its row-block networks (``method.agent.hand_gradients=false``),
beside ``td3bc``'s by-hand ones. With ``--jax-python``, the row
``jax_td3bc`` (``jax_td3bc.py``: the same TD3+BC fully jitted in JAX, the authors' stack, run by an
interpreter that has jax) joins the rounds, and each TD3+BC row gets its ratio to it. Rows are timed in
interleaved rounds (every row once per round; the median round is reported), so a machine whose
speed drifts slows every row alike; each row lives in its own process, as a training run does (in
one process, a step after CQL's gigabyte-sized ones ran up to 2x slower here). A ``:matmul-medium``
row runs with ``matmul_precision=medium`` (float32 networks, bfloat16 products); by default the
``:bf16`` and ``:matmul-medium`` rows are left out on a device without bfloat16 products, where
they would time reference kernels or a second fp32 row (name them to time them anyway). The same run
measures the fp32, bf16 and medium matrix-multiply peaks. An fp32 row's roof on a CPU is the fastest
of PyTorch's own fp32 product (MKL's), the same product through numpy's BLAS and through oneDNN's
linear (``fp32_roof_parts`` keeps each per round): the fused steps' products are numpy's, and on a Zen 5
EPYC numpy's OpenBLAS ran the layer shape at 422 GFLOP/s where PyTorch's ran it at 171, so a fraction
of PyTorch's alone read 133%; oneDNN's ran it 1.9x faster than an OpenBLAS held to its Haswell kernels.
The layer-shape roof a row is a fraction of is measured again before every round
(``roof_rounds``), and a row's fraction is the median over rounds of its rate over that round's roof,
so a machine that drifts within a run moves both sides of the ratio. Also recorded: the memory-copy
bandwidth, the analytic FLOPs of a TD3+BC and a CQL update (``flops.py``) and the sampler's
transitions/s and windows/s.
The rows run under the OpenMP wait policy every command sets (``srtd_torchrl/threads.py``: idle
threads sleep, unless ``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT`` is set), so they time the step as
training runs it; ``OMP_WAIT_POLICY=ACTIVE python benchmarks/throughput.py ...`` times it with
spinning threads. Prints tables and writes ``benchmarks/results/throughput-<date>.json``.

    python benchmarks/throughput.py                         # everything, about 15 minutes on 2 cores
    python benchmarks/throughput.py --methods td3bc td3bc:bf16 td3bc_torchrl --rounds 5
    python benchmarks/throughput.py --methods cql cql:bf16 plain_cql cql_torchrl
    python benchmarks/throughput.py --methods td3bc plain_td3bc td3bc_torchrl --jax-python /tmp/jax/bin/python
    python benchmarks/throughput.py --device cuda           # on a GPU: the networks there, data on the CPU
"""

from __future__ import annotations

import srtd_torchrl  # noqa: F401  (first: the package's OpenMP wait policy, as training has it, before torch loads)

# isort: split
import argparse
import datetime
import json
import multiprocessing
import os
import platform
import shlex
import shutil
import statistics
import subprocess
import sys
import time
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path

import torch
from flops import (
    copy_gbps,
    cpu_fp32_roof_parts,
    cpu_model,
    cql_update_flops,
    embedding_update_flops,
    matmul_gflops,
    numpy_matmul_gflops,
    onednn_matmul_gflops,
    synchronize,
    td3bc_update_flops,
)
from hydra import compose, initialize_config_module
from plain_cql import PlainCQL
from plain_td3bc import PlainTD3BC
from tensordict import TensorDict

from srtd_torchrl.conditioning import OneHotConditioning
from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.data.buffer import memmap_buffer
from srtd_torchrl.data.samplers import WindowSampler, episode_bounds
from srtd_torchrl.device import has_bf16_products, resolve_device, set_flush_denormal, set_matmul_precision
from srtd_torchrl.embedding import EmbeddingLearner
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.stages import build_stages
from srtd_torchrl.threads import wait_settings
from srtd_torchrl.train import build_method
from srtd_torchrl.versions import package_versions

OBS, ACT, TASKS, EPISODE = 39, 4, 10, 200
LATENT = 4  # SRTD's agent conditions on z (appendix Table 3: latent 4)
LAYER_SHAPE = (1280, 256, 256)  # the roof's product: a paper batch through a 256-wide hidden layer
RESULTS = Path(__file__).resolve().parent / "results"
VARIANTS = {  # row -> (conf/method entry, extra overrides)
    "td3bc": ("td3bc", []),
    "td3bc:bf16": ("td3bc", ["method.agent.precision=bf16"]),
    "td3bc:bf16+compile": ("td3bc", ["method.agent.precision=bf16", "method.agent.compile=true"]),
    "td3bc:matmul-medium": ("td3bc", ["matmul_precision=medium"]),
    "td3bc:torch-rows": ("td3bc", ["method.agent.row_blocks=false"]),  # PyTorch's kernels for every batch
    "td3bc:autograd": ("td3bc", ["method.agent.hand_gradients=false"]),  # row-block networks, autograd's gradients
    "srtd_agent": ("srtd", []),
    "srtd_agent:bf16": ("srtd", ["method.agent.precision=bf16"]),
    "srtd_agent:matmul-medium": ("srtd", ["matmul_precision=medium"]),
    "td3bc_torchrl": ("td3bc_torchrl", []),
    "cql": ("cql", []),
    "cql:bf16": ("cql", ["method.agent.precision=bf16", "method.agent.loss.chunk_rows=1024"]),  # PyTorch's kernels
    "cql:matmul-medium": ("cql", ["matmul_precision=medium", "method.agent.loss.chunk_rows=1024"]),
    "cql:torch-rows": ("cql", ["method.agent.row_blocks=false", "method.agent.loss.chunk_rows=1024"]),
    "cql_torchrl": ("cql_torchrl", []),
    "cql:ftz": ("cql", ["flush_denormal=true"]),
    "cql:saturated": ("cql", []),  # the policy's output layer scaled up, see saturate_policy
    "cql:saturated+ftz": ("cql", ["flush_denormal=true"]),
    "cds": ("cds", []),
    "pcgrad": ("pcgrad", []),
    # whole-batch task gradients, one vmapped backward (which row blocks cannot run under)
    "pcgrad:batched": ("pcgrad", ["method.agent.gradient_mode=batched", "method.agent.row_blocks=false"]),
    "pcgrad:bf16": ("pcgrad", ["method.agent.precision=bf16"]),
    "pcgrad:matmul-medium": ("pcgrad", ["matmul_precision=medium"]),
    "pcgrad_torchrl": ("pcgrad_torchrl", []),
    "softmod": ("softmod", []),
    "softmod:bf16": ("softmod", ["method.agent.precision=bf16"]),
    "softmod_torchrl": ("cql_torchrl", ["+body@method.agent.body=softmod"]),
    "softmod_td3bc": ("softmod_td3bc", []),
    "softmod_td3bc:bf16": ("softmod_td3bc", ["method.agent.precision=bf16"]),
    "softmod_td3bc:matmul-medium": ("softmod_td3bc", ["matmul_precision=medium"]),
    "softmod_td3bc_torchrl": ("td3bc_torchrl", ["+body@method.agent.body=softmod"]),
}
SRTD_EMBEDDING = {"n": 4, "latent_dim": LATENT, "skill_hidden": (256, 256, 256), "task_hidden": (256, 256)}  # srtd.yaml
PRETRAIN_ROWS = {"srtd_pretrain": [], "srtd_pretrain:torch-rows": ["method.stages.embedding.row_blocks=false"],
                 "srtd_pretrain:matmul-medium": ["matmul_precision=medium"],
                 "srtd_pretrain:bf16": ["method.stages.embedding.precision=bf16"]}  # row -> overrides
PLAIN_ROWS = {"plain_td3bc": PlainTD3BC, "plain_cql": PlainCQL}  # row -> the plain-PyTorch learner
ROWS = [*VARIANTS, *PLAIN_ROWS, *PRETRAIN_ROWS]
JAX_ROW = "jax_td3bc"  # jax_td3bc.py in its own interpreter: --jax-python
TD3BC_ROWS = {"td3bc": TASKS, "td3bc:bf16": TASKS, "td3bc:bf16+compile": TASKS, "td3bc:matmul-medium": TASKS,
              "td3bc:torch-rows": TASKS, "td3bc:autograd": TASKS, "td3bc_torchrl": TASKS, "plain_td3bc": TASKS,
              JAX_ROW: TASKS,
              "srtd_agent": LATENT, "srtd_agent:bf16": LATENT, "srtd_agent:matmul-medium": LATENT}  # row -> context
CQL_ROWS = ("cql", "cql:bf16", "cql:matmul-medium", "cql:torch-rows",  # rows whose update is the reference CQL(H) math
            "plain_cql")
BASELINES = {"td3bc_torchrl": TD3BC_ROWS,  # TorchRL loop -> the rows it is for (the JAX row's ratio is vs_jax)
             "pcgrad_torchrl": ("pcgrad", "pcgrad:batched", "pcgrad:bf16", "pcgrad:matmul-medium", "pcgrad_torchrl"),
             "cql_torchrl": (*CQL_ROWS, "cql_torchrl", "cds", "cql:ftz", "cql:saturated", "cql:saturated+ftz"),
             "softmod_td3bc_torchrl": ("softmod_td3bc", "softmod_td3bc:bf16", "softmod_td3bc:matmul-medium",
                                       "softmod_td3bc_torchrl"),
             "softmod_torchrl": ("softmod", "softmod:bf16", "softmod_torchrl"),
             "srtd_pretrain:torch-rows": tuple(PRETRAIN_ROWS)}  # the embedding step on PyTorch's own kernels


def synthetic_transitions(n: int, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    task = (torch.arange(n) // EPISODE) % TASKS
    data = TensorDict({
        "observation": torch.randn(n, OBS, generator=g), "action": torch.rand(n, ACT, generator=g) * 2 - 1,
        "task_id": task, "quality": torch.rand(n, 1, generator=g),
        "next": {"observation": torch.randn(n, OBS, generator=g), "reward": torch.randn(n, 1, generator=g),
                 "task_rewards": torch.randn(n, TASKS, generator=g),  # CDS's relabelled rewards
                 "done": torch.zeros(n, 1, dtype=torch.bool), "terminated": torch.zeros(n, 1, dtype=torch.bool)},
    }, [n])
    OneHotConditioning(num_tasks=TASKS).annotate(data)
    return data


def with_context(data: TensorDict, size: int, seed: int = 1) -> TensorDict:
    """The transitions with a ``size``-wide task context (e.g. SRTD's z) in place of the one-hot."""
    g = torch.Generator().manual_seed(seed)
    out = data.clone()
    out["task_context"] = torch.randn(data.shape[0], size, generator=g)
    out["next", "task_context"] = out["task_context"]
    return out


def window_buffer(data: TensorDict, *, batch: int, n: int):
    start, end = episode_bounds(torch.arange(data.shape[0]) // EPISODE)
    return memmap_buffer(data, sampler=WindowSampler(start, end, past=n, future=n),
                         batch_size=batch, seed=0)


def on_device(sample: Callable[[], TensorDict], device: torch.device) -> Callable[[], TensorDict]:
    """``sample``, its batches sent to ``device`` as the trainer sends them (the buffer stays on the CPU)."""
    return sample if device.type == "cpu" else lambda: sample().to(device, non_blocking=True)


def build_row(name: str, data: TensorDict, batch_override: int | None, device: torch.device
              ) -> tuple[Callable, Callable, int]:
    """``(update, sample, batch)`` of one row, its networks on ``device`` (and this process's float32
    matmul precision the row's)."""
    torch.manual_seed(0)
    if name in PRETRAIN_ROWS:
        overrides = ["method=srtd", *PRETRAIN_ROWS[name]]
    elif name in PLAIN_ROWS:
        overrides = ["method=td3bc"]  # only for the batch size and the matmul precision
    else:
        entry, extra = VARIANTS[name]
        overrides = [f"method={entry}", "seed=0", *extra]
    cfg = compose("train", overrides=["scale=paper", *overrides])
    set_matmul_precision(cfg.matmul_precision, device=device, where="benchmarks/throughput.py", key=name)
    if name in PRETRAIN_ROWS:
        batch = batch_override or int(cfg.scale.embedding.batch_size)
        stage = build_stages(cfg.method)["embedding"]
        learner = EmbeddingLearner(observation_dim=OBS, action_dim=ACT, n=stage.n, **stage.learner).to(device)
        buffer = window_buffer(data, batch=batch, n=learner.n)
        return learner.update, on_device(buffer.sample, device), batch
    batch = batch_override or int(cfg.scale.train.batch_size)
    if name in PLAIN_ROWS:
        learner = PLAIN_ROWS[name](observation_dim=OBS + TASKS, action_dim=ACT, device=device)
        return learner.update, on_device(memmap_buffer(data, batch_size=batch, seed=0).sample, device), batch
    context = TD3BC_ROWS.get(name, TASKS)
    source = data if context == TASKS else with_context(data, context)
    method = build_method(cfg, observation_dim=OBS, context_dim=context, action_dim=ACT, normalizer=None).to(device)
    if "saturated" in name:
        saturate_policy(method)
    return method.update, on_device(memmap_buffer(source, batch_size=batch, seed=0).sample, device), batch


@torch.no_grad()
def saturate_policy(method, scale: float = 30.0) -> None:
    """Scale the actor's output layer so that its tanh-Gaussian saturates, as a trained CQL policy's can;
    the critics' backward then carries subnormal floats."""
    for param in list(method.loss_module.actor_network.parameters())[-2:]:
        param.mul_(scale)


def timed_block(update: Callable, sample: Callable, *, seconds: float, device: torch.device,
                min_updates: int = 2) -> float:
    """Updates/s over a block of at least ``seconds`` (sampling included; a GPU's queued work finished)."""
    synchronize(device)
    done, start = 0, time.perf_counter()
    while done < min_updates or time.perf_counter() - start < seconds:
        update(sample())
        done += 1
    synchronize(device)
    return done / (time.perf_counter() - start)


def serve_row(conn: Connection, name: str, batch_override: int | None, threads: int, warmup: int,
              device: torch.device) -> None:
    """A row's process: build and warm the row, send its batch size, then time a block per request."""
    try:
        if "flush_denormal=true" in VARIANTS.get(name, ("", []))[1]:
            set_flush_denormal(True, where="benchmarks/throughput.py", key=name)  # before the first parallel op
        torch.set_num_threads(threads)
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            update, sample, batch = build_row(name, synthetic_transitions(50 * EPISODE * TASKS), batch_override,
                                              device)
        for _ in range(warmup):
            update(sample())
        conn.send(batch)
        while (seconds := conn.recv()) is not None:
            conn.send(timed_block(update, sample, seconds=seconds, device=device))
    except Exception:  # the parent raises it with the row's name
        conn.send(traceback.format_exc())


class RowProcess:
    """One benchmark row in its own process; only the row asked to :meth:`time` runs."""

    def __init__(self, name: str, *, batch_override: int | None, threads: int, warmup: int,
                 device: torch.device) -> None:
        # CPU: forked before the parent runs parallel kernels; CUDA cannot be used in a forked child
        context = multiprocessing.get_context("fork" if device.type == "cpu" else "spawn")
        self.name = name
        self._conn, child = context.Pipe()
        self._process = context.Process(target=serve_row, args=(child, name, batch_override, threads, warmup, device),
                                        daemon=True)
        self._process.start()
        child.close()

    def _receive(self) -> float | int:
        try:
            reply = self._conn.recv()
        except EOFError:
            raise RuntimeError(f"row {self.name}: its process died (exit code {self._process.exitcode})") from None
        if isinstance(reply, str):
            raise RuntimeError(f"row {self.name} failed:\n{reply}")
        return reply

    def batch(self) -> int:
        """Wait until the row is built and warmed up; its batch size."""
        return int(self._receive())

    def time(self, seconds: float) -> float:
        """Updates/s over one timed block."""
        self._conn.send(seconds)
        return float(self._receive())

    def close(self) -> None:
        self._conn.send(None)
        self._process.join()


class JaxRowProcess:
    """The JAX reference (``jax_td3bc.py --serve``) run by another interpreter, behind :class:`RowProcess`'s
    interface; its CPU affinity is this process's first ``threads`` CPUs, as XLA sizes its pool by them."""

    def __init__(self, python: str, *, batch_override: int | None, threads: int, warmup: int) -> None:
        self.name = JAX_ROW
        cpus = sorted(os.sched_getaffinity(0))[:threads]
        command = [python, str(Path(__file__).with_name("jax_td3bc.py")), "--serve", "--warmup", str(warmup),
                   *(["--batch", str(batch_override)] if batch_override else [])]  # else its own, the paper's
        self._process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                         preexec_fn=lambda: os.sched_setaffinity(0, cpus))

    def _receive(self) -> str:
        line = self._process.stdout.readline()
        if not line:
            raise RuntimeError(f"row {self.name}: {self._process.args[0]} exited with code {self._process.wait()} "
                               "(is jax installed for that interpreter? see jax_td3bc.py)")
        return line

    def batch(self) -> int:
        return int(self._receive())

    def time(self, seconds: float) -> float:
        return self._ask(f"{seconds}")

    def matmul(self, seconds: float) -> float:
        """GFLOP/s of XLA's own product at the roof's layer shape."""
        return self._ask(f"matmul {seconds}")

    def _ask(self, line: str) -> float:
        self._process.stdin.write(f"{line}\n")
        self._process.stdin.flush()
        return float(self._receive())

    def close(self) -> None:
        self._process.stdin.write("\n")
        self._process.stdin.flush()
        self._process.wait()


def sampler_rates(data: TensorDict, *, batch: int, window_batch: int, n: int, seconds: float) -> dict[str, float]:
    def per_second(sample: Callable, size: int) -> float:
        sample()
        done, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            sample()
            done += 1
        return done * size / (time.perf_counter() - start)

    return {"transitions_per_s": per_second(memmap_buffer(data, batch_size=batch, seed=0).sample, batch),
            "windows_per_s": per_second(window_buffer(data, batch=window_batch, n=n).sample, window_batch)}


def default_rows(device: torch.device) -> tuple[list[str], list[str]]:
    """``(rows to time, rows left out)`` when ``--methods`` is not given: every row, less the reduced-precision
    ones where ``device`` has no bfloat16 products."""
    if has_bf16_products(device):
        return list(ROWS), []
    reduced = [name for name in ROWS if ":bf16" in name or ":matmul-medium" in name]
    return [name for name in ROWS if name not in reduced], reduced


def row_flops(name: str, batch: int) -> float | None:
    """The analytic FLOPs of one update of a row (``flops.py``), where the row has a count."""
    if name in TD3BC_ROWS:
        return td3bc_update_flops(batch=batch, observation_dim=OBS + TD3BC_ROWS[name], action_dim=ACT,
                                  hidden=(256, 256, 256))
    if name in CQL_ROWS:
        return cql_update_flops(batch=batch, observation_dim=OBS + TASKS, action_dim=ACT, hidden=(256, 256, 256))
    if name in PRETRAIN_ROWS:
        return embedding_update_flops(batch=batch, observation_dim=OBS, action_dim=ACT, **SRTD_EMBEDDING)
    return None


def peak_key(name: str) -> str:
    """Which of :func:`matmul_peaks` a row's products are measured against."""
    return "bf16_layer" if "bf16" in name else "fp32_medium_layer" if "matmul-medium" in name else "fp32_layer"


def layer_peak(key: str, device: torch.device, *, seconds: float) -> float:
    """GFLOP/s of the layer-shape product (1280x256 @ 256x256) that :func:`peak_key` ``key`` names."""
    if key == "fp32_medium_layer":
        torch.set_float32_matmul_precision("medium")  # float32 operands, bfloat16 products
        try:
            return matmul_gflops(torch.float32, *LAYER_SHAPE, seconds=seconds, device=device)
        finally:
            torch.set_float32_matmul_precision("highest")
    dtype = torch.bfloat16 if key == "bf16_layer" else torch.float32
    return matmul_gflops(dtype, *LAYER_SHAPE, seconds=seconds, device=device)


def matmul_peaks(device: torch.device, *, seconds: float) -> dict[str, float]:
    """fp32, bf16 and medium-precision matmul GFLOP/s at 1024² and at the layer shape (1280x256 @ 256x256).

    Without bfloat16 products, bf16 is measured at the layer shape only: its reference kernels take
    about 3 s per 1024³ product on a 2-core Zen 2, to say what the layer shape already says.
    """
    peaks = {"fp32_square_1024": matmul_gflops(torch.float32, 1024, 1024, 1024, seconds=seconds, device=device),
             "fp32_layer": layer_peak("fp32_layer", device, seconds=seconds)}
    if has_bf16_products(device):
        peaks["bf16_square_1024"] = matmul_gflops(torch.bfloat16, 1024, 1024, 1024, seconds=seconds, device=device)
    peaks["bf16_layer"] = layer_peak("bf16_layer", device, seconds=seconds)
    peaks["fp32_medium_layer"] = layer_peak("fp32_medium_layer", device, seconds=seconds)
    return peaks


def fraction_keys(names: list[str], device: torch.device) -> list[str]:
    """The peaks that rows ``names`` are fractions of: those with a FLOP count, bf16 ones only where the
    device has bfloat16 products (elsewhere the bf16 "peak" is a reference kernel's)."""
    keys = {peak_key(name) for name in names if row_flops(name, 1) is not None}
    return sorted(key for key in keys if key != "bf16_layer" or has_bf16_products(device))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--methods", nargs="+", choices=ROWS, metavar="ROW",
                        help=f"rows to time (default: all of {', '.join(ROWS)}; on a device without bfloat16 "
                             "products, all but the :bf16 and :matmul-medium ones)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median reported)")
    parser.add_argument("--seconds", type=float, default=4.0, help="timed seconds per row per round")
    parser.add_argument("--warmup", type=int, default=3, help="untimed updates per row before round 1")
    parser.add_argument("--peak-seconds", type=float, default=1.0,
                        help="timed seconds per matrix-multiply peak, the rows' roofs once more per round (half "
                             "that per copy bandwidth)")
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--batch", type=int, default=None, help="override the paper batch sizes (1280; SRTD 2048)")
    parser.add_argument("--output-dir", type=Path, default=RESULTS, help="where the JSON goes")
    parser.add_argument("--device", default="cpu", help="where the networks run: cpu, cuda, cuda:<index> or auto")
    parser.add_argument("--jax-python", default=None, metavar="PYTHON",
                        help=f"an interpreter with jax and optax: adds the row {JAX_ROW} (jax_td3bc.py, the "
                             "authors' stack) to the rounds, and each TD3+BC row's ratio to it")
    args = parser.parse_args()
    try:
        device = resolve_device(args.device, where="benchmarks/throughput.py", key="--device")
    except SrtdError as err:
        parser.error(str(err))
    if args.jax_python is not None and shutil.which(args.jax_python) is None:
        parser.error(f"--jax-python: got {args.jax_python!r}, expected an executable Python interpreter that has "
                     "jax and optax")
    if args.jax_python is not None and device.type != "cpu":
        parser.error(f"--jax-python: the JAX row runs on the CPU, so it is no reference for --device {device}")
    cpu = {"model": cpu_model(), "capability": torch.backends.cpu.get_cpu_capability(),
           "bf16_products": has_bf16_products(torch.device("cpu"))}
    print(f"CPU: {cpu['model']} ({cpu['capability']}, {'with' if cpu['bf16_products'] else 'no'} bfloat16 "
          f"products), {args.threads} threads; networks on {device}", flush=True)
    if args.methods is None:
        args.methods, left_out = default_rows(device)
        if left_out:
            print(f"left out, as {device} has no bfloat16 products (name them with --methods to time them): "
                  + ", ".join(left_out), flush=True)
    workers = {name: RowProcess(name, batch_override=args.batch, threads=args.threads, warmup=args.warmup,
                                device=device)
               for name in args.methods}  # built and warmed up side by side, then timed one at a time
    if args.jax_python is not None:
        workers[JAX_ROW] = JaxRowProcess(args.jax_python, batch_override=args.batch, threads=args.threads,
                                         warmup=args.warmup)
    batches = {name: worker.batch() for name, worker in workers.items()}
    torch.set_num_threads(args.threads)
    data = synthetic_transitions(50 * EPISODE * TASKS)
    peaks = matmul_peaks(device, seconds=args.peak_seconds)
    other_blas = None
    if device.type == "cpu":  # the same product by numpy's BLAS, which need not be PyTorch's (MKL's)
        numpy_product = numpy_matmul_gflops(*LAYER_SHAPE, threads=args.threads, seconds=args.peak_seconds)
        peaks["fp32_layer_numpy"], other_blas = numpy_product["gflops"], numpy_product["blas"]
        onednn = onednn_matmul_gflops(*LAYER_SHAPE, seconds=args.peak_seconds)
        if onednn is not None:
            peaks["fp32_layer_onednn"] = onednn
    if JAX_ROW in workers:  # and by XLA's own kernels
        peaks["fp32_layer_xla"] = workers[JAX_ROW].matmul(args.peak_seconds)
    print("matmul GFLOP/s: " + ", ".join(f"{k} {v:.0f}" for k, v in peaks.items()), flush=True)
    bandwidth = {"copy_2.5MB": copy_gbps(2.5, seconds=args.peak_seconds / 2, device=device),  # one activation
                 "copy_64MB": copy_gbps(64, seconds=args.peak_seconds / 2, device=device)}  # past this CPU's L2
    print("memory copy GB/s: " + ", ".join(f"{k} {v:.1f}" for k, v in bandwidth.items()), flush=True)
    rates: dict[str, list[float]] = {name: [] for name in workers}
    roof_keys = fraction_keys(list(workers), device)
    roof_rounds: list[dict[str, float]] = []  # measured again before every round: a drifting machine drifts both
    fp32_roof_parts: list[dict[str, float]] = []
    for round_ in range(args.rounds):
        roofs = {}
        for key in roof_keys:
            if key == "fp32_layer" and device.type == "cpu":  # the fused steps' products are numpy's
                fp32_roof_parts.append(cpu_fp32_roof_parts(*LAYER_SHAPE, threads=args.threads,
                                                           seconds=args.peak_seconds))
                roofs[key] = max(fp32_roof_parts[-1].values())
            else:
                roofs[key] = layer_peak(key, device, seconds=args.peak_seconds)
        roof_rounds.append(roofs)
        for name, worker in workers.items():
            rates[name].append(worker.time(args.seconds))
        print(f"round {round_ + 1}/{args.rounds}: " + ", ".join(f"{k} {v[-1]:.2f}" for k, v in rates.items())
              + " | roof " + ", ".join(f"{k} {v:.0f}" for k, v in roof_rounds[-1].items()), flush=True)
    for worker in workers.values():
        worker.close()
    rows = []
    for name, batch in batches.items():
        row = {"method": name, "batch": batch, "updates_per_s": statistics.median(rates[name]),
               "rounds": rates[name]}
        flops = row_flops(name, batch)
        if flops is not None:
            row |= {"gflop_per_update": flops / 1e9, "gflops": flops * row["updates_per_s"] / 1e9}
            key = peak_key(name)
            if key in roof_keys:  # each round's rate over the roof measured just before it
                fractions = [flops * rate / 1e9 / roof[key]
                             for rate, roof in zip(rates[name], roof_rounds, strict=True)]
                row |= {"fraction_of_peak": statistics.median(fractions), "fraction_rounds": fractions}
        rows.append(row)
    by_name = {r["method"]: r["updates_per_s"] for r in rows}
    for row in rows:
        base = next((b for b, family in BASELINES.items() if row["method"] in family and b in by_name), None)
        if base is not None:
            row["baseline"], row["vs_baseline"] = base, row["updates_per_s"] / by_name[base]
        if JAX_ROW in by_name and row["method"] in TD3BC_ROWS and TD3BC_ROWS[row["method"]] == TASKS:
            row["vs_jax"] = row["updates_per_s"] / by_name[JAX_ROW]
    print("\n| row | batch | updates/s | vs its baseline | GFLOP/s | of matmul peak |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        ratio = f"{row['vs_baseline']:.2f}x ({row['baseline']})" if "baseline" in row else "n/a"
        gflops = f"{row['gflops']:.0f}" if "gflops" in row else ""
        frac = f"{row['fraction_of_peak']:.0%}" if "fraction_of_peak" in row else ""
        print(f"| {row['method']} | {row['batch']} | {row['updates_per_s']:.2f} | {ratio} | {gflops} | {frac} |")
    if JAX_ROW in by_name:
        print(f"\nagainst {JAX_ROW} (the authors' stack, same rounds): "
              + ", ".join(f"{r['method']} {r['vs_jax']:.2f}x" for r in rows if "vs_jax" in r))
    sampler = sampler_rates(data, batch=args.batch or 1280, window_batch=args.batch or 2048, n=4,
                            seconds=min(args.seconds, 2.0))
    consumption = {"transitions_per_s": max((r["updates_per_s"] * r["batch"] for r in rows
                                             if r["method"] not in PRETRAIN_ROWS), default=None),
                   "windows_per_s": max((r["updates_per_s"] * r["batch"] for r in rows
                                         if r["method"] in PRETRAIN_ROWS), default=None)}
    print("\n| sampler | per second | fastest consumer | headroom |\n|---|---|---|---|")
    for key, value in sampler.items():
        used = consumption[key]
        print(f"| {key.removesuffix('_per_s')} | {value:,.0f} | {used:,.0f} | {value / used:.1f}x |" if used
              else f"| {key.removesuffix('_per_s')} | {value:,.0f} | n/a | n/a |")
    stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    args.output_dir.mkdir(parents=True, exist_ok=True)
    out = args.output_dir / f"throughput-{stamp}.json"
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(json.dumps({
        "rows": rows, "matmul_gflops": peaks, "roof_rounds": roof_rounds, "fp32_roof_parts": fp32_roof_parts,
        "copy_gbps": bandwidth, "sampler": sampler,
        "consumption": consumption,
        "threads": args.threads, "openmp_wait": wait_settings(), "rounds": args.rounds, "seconds": args.seconds,
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(), "cpu": cpu, "torch_device": str(device), "numpy_blas": other_blas,
        "gpu": torch.cuda.get_device_name(device) if device.type == "cuda" else None,
        "package_versions": package_versions(), "date": stamp,
        "command": "python benchmarks/throughput.py " + shlex.join(sys.argv[1:]),
    }, indent=2))
    tmp.replace(out)
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
