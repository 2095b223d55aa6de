"""Where one training step's time goes: its products against the matmul roof, and everything else.

Builds a row exactly as ``throughput.py`` does (its real ``conf/method`` entry at the paper's
sizes, batches sampled from the package's replay buffer), times it in blocks, then profiles a
few updates with ``torch.profiler``. It reports the step's GFLOP/s and fraction of the fp32
roof measured in the same run (on a CPU the fastest of PyTorch's, numpy's and oneDNN's product, as
``throughput.py`` takes it), the share of the step's time spent in matrix products and the
rate those products ran at (the analytic FLOPs over their time), and the ops that take the rest.
The products' rate bounds what removing the rest could give: a step whose products run at 87%
of the roof cannot pass 87% however little else it does. The embedding networks' MLPs in row blocks
(``srtd_torchrl/modules/row_threads.py``) count as products, their bias and ReLU passes with them, and so do
the pool runs of TD3+BC's by-hand gradients (``srtd_torchrl/objectives/td3bc_row_blocks.py``), which also hold
the per-row loss arithmetic.
Like ``throughput.py``, it runs under the OpenMP wait policy that training runs with. Prints a table
and writes
``benchmarks/results/profile-<row>-<date>.json``.

    python benchmarks/profile_step.py --method td3bc
    python benchmarks/profile_step.py --method cql --updates 6
    python benchmarks/profile_step.py --method srtd_pretrain --blocks 2
"""

from __future__ import annotations

import srtd_torchrl  # noqa: F401  (first: the package's OpenMP wait policy, as training has it, before torch loads)

# isort: split
import argparse
import datetime
import json
import os
import shlex
import statistics
import sys
from pathlib import Path

import torch
from flops import cpu_fp32_roof_parts, cpu_model
from hydra import initialize_config_module
from throughput import (
    EPISODE,
    LAYER_SHAPE,
    RESULTS,
    ROWS,
    TASKS,
    VARIANTS,
    build_row,
    matmul_peaks,
    peak_key,
    row_flops,
    synthetic_transitions,
    timed_block,
)
from torch.profiler import ProfilerActivity, profile

from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.device import set_flush_denormal
from srtd_torchrl.objectives.td3bc_row_blocks import PROFILE_LABEL
from srtd_torchrl.threads import wait_settings
from srtd_torchrl.versions import package_versions

PRODUCTS = ("aten::mm", "aten::bmm", "aten::addmm", "aten::baddbmm", "aten::addmm_", "aten::baddbmm_",
            "aten::addbmm", "aten::matmul_out", "aten::_addmm_activation",  # ops whose self time is a GEMM
            "_RowBlocksMLP", "_RowBlocksMLPBackward",  # an MLP's products on threads, with its bias and ReLU passes
            PROFILE_LABEL)  # TD3+BC's by-hand steps' pool runs: their networks' products, bias and ReLU passes


def op_times(prof: profile, updates: int) -> dict[str, dict[str, float]]:
    """``{op: {"ms_per_update", "calls_per_update"}}`` by self CPU time, largest first."""
    ops = {e.key: {"ms_per_update": e.self_cpu_time_total / 1e3 / updates, "calls_per_update": e.count / updates}
           for e in prof.key_averages() if e.self_cpu_time_total > 0}
    return dict(sorted(ops.items(), key=lambda kv: -kv[1]["ms_per_update"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--method", default="td3bc", choices=ROWS, metavar="ROW", help="a throughput.py row")
    parser.add_argument("--updates", type=int, default=20, help="profiled updates")
    parser.add_argument("--blocks", type=int, default=3, help="timed blocks before the profile (median reported)")
    parser.add_argument("--seconds", type=float, default=3.0, help="seconds per timed block")
    parser.add_argument("--warmup", type=int, default=5, help="untimed updates first")
    parser.add_argument("--batch", type=int, default=None, help="override the paper batch size")
    parser.add_argument("--top", type=int, default=12, help="ops listed")
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--output-dir", type=Path, default=RESULTS, help="where the JSON goes")
    args = parser.parse_args()
    if "flush_denormal=true" in VARIANTS.get(args.method, ("", []))[1]:  # as throughput.py's row process
        set_flush_denormal(True, where="benchmarks/profile_step.py", key=args.method)
    torch.set_num_threads(args.threads)
    device = torch.device("cpu")
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        update, sample, batch = build_row(args.method, synthetic_transitions(50 * EPISODE * TASKS), args.batch,
                                          device)
    for _ in range(args.warmup):
        update(sample())
    rates = [timed_block(update, sample, seconds=args.seconds, device=device) for _ in range(args.blocks)]
    peaks = matmul_peaks(device, seconds=1.0)
    roof_parts = None
    if device.type == "cpu" and peak_key(args.method) == "fp32_layer":  # as throughput.py's roof
        roof_parts = cpu_fp32_roof_parts(*LAYER_SHAPE, threads=args.threads, seconds=1.0)
        peaks["fp32_layer"] = max(roof_parts.values())
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(args.updates):
            update(sample())
    ops = op_times(prof, args.updates)
    total = sum(o["ms_per_update"] for o in ops.values())
    products = sum(o["ms_per_update"] for k, o in ops.items() if k in PRODUCTS)
    flops, peak = row_flops(args.method, batch), peaks[peak_key(args.method)]
    rate = statistics.median(rates)
    report = {"method": args.method, "batch": batch, "updates_per_s": rate, "blocks": rates,
              "profiled_ms_per_update": total, "products_ms_per_update": products,
              "products_share": products / total, "roof_gflops": peak, "fp32_roof_parts": roof_parts,
              "matmul_gflops": peaks, "ops": ops}
    print(f"{args.method} at batch {batch}: {rate:.2f} updates/s (blocks {', '.join(f'{r:.2f}' for r in rates)}), "
          f"{args.threads} threads, roof {peak:.0f} GFLOP/s")
    if flops is not None:
        report |= {"gflop_per_update": flops / 1e9, "gflops": flops * rate / 1e9,
                   "fraction_of_roof": flops * rate / 1e9 / peak,
                   "products_gflops": flops / 1e9 / (products / 1e3) if products else None}
        at = (f"at {report['products_gflops']:.0f} GFLOP/s ({report['products_gflops'] / peak:.0%} of the roof)"
              if products else "(no products seen by the profiler)")
        print(f"step: {report['gflops']:.0f} GFLOP/s, {report['fraction_of_roof']:.0%} of the roof; products: "
              f"{report['products_share']:.0%} of the profiled time {at}")
    print("\n| op | ms per update | share | calls per update |\n|---|---|---|---|")
    for key, op in list(ops.items())[:args.top]:
        print(f"| {key}{' (product)' if key in PRODUCTS else ''} | {op['ms_per_update']:.2f} | "
              f"{op['ms_per_update'] / total:.1%} | {op['calls_per_update']:.0f} |")
    stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    report |= {"cpu": cpu_model(), "cpu_count": os.cpu_count(), "threads": args.threads, "openmp_wait": wait_settings(),
               "package_versions": package_versions(), "date": stamp,
               "command": "python benchmarks/profile_step.py " + shlex.join(sys.argv[1:])}
    args.output_dir.mkdir(parents=True, exist_ok=True)
    out = args.output_dir / f"profile-{args.method.replace(':', '-')}-{stamp}.json"
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(json.dumps(report, indent=2))
    tmp.replace(out)
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
