"""Updates/s of each method's training step at the paper's hyperparameters, side by side.

Every method is built from its real ``conf/method`` entry (appendix networks and losses) and
timed on the same synthetic MT10-shaped batch source (obs 39, act 4, 10 tasks), sampling from
the project's replay buffer inside the loop, as in training. Ratios are against TD3+BC in the
same run, so they survive a change of machine. Prints a table and writes
``benchmarks/results/throughput-<date>.json``.

    python benchmarks/throughput.py                     # all methods, paper batch sizes
    python benchmarks/throughput.py --methods td3bc cql --updates 20 --threads 2
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_module
from tensordict import TensorDict

from srtd_torchrl.conditioning import OneHotConditioning
from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.data.buffer import memmap_buffer
from srtd_torchrl.embedding import EmbeddingLearner
from srtd_torchrl.train import build_method
from srtd_torchrl.versions import package_versions

OBS, ACT, TASKS = 39, 4, 10
AGENT_METHODS = ("td3bc", "cql", "pcgrad", "softmod", "softmod_td3bc")
RESULTS = Path(__file__).resolve().parent / "results"


def synthetic_transitions(n: int, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    task = torch.arange(n) % TASKS
    data = TensorDict({
        "observation": torch.randn(n, OBS, generator=g), "action": torch.rand(n, ACT, generator=g) * 2 - 1,
        "task_id": task,
        "next": {"observation": torch.randn(n, OBS, generator=g), "reward": torch.randn(n, 1, generator=g),
                 "done": torch.zeros(n, 1, dtype=torch.bool), "terminated": torch.zeros(n, 1, dtype=torch.bool)},
    }, [n])
    OneHotConditioning(num_tasks=TASKS).annotate(data)
    return data


def synthetic_windows(batch: int, n: int = 4, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    w = 2 * n
    return TensorDict({
        "observation": torch.randn(batch, w, OBS, generator=g),
        "action": torch.rand(batch, w, ACT, generator=g) * 2 - 1,
        "window_mask": torch.ones(batch, w, dtype=torch.bool), "quality": torch.rand(batch, w, 1, generator=g),
        "next": {"observation": torch.randn(batch, w, OBS, generator=g),
                 "reward": torch.randn(batch, w, 1, generator=g)},
    }, [batch, w])


def time_updates(update, sample, *, updates: int, warmup: int) -> float:
    for _ in range(warmup):
        update(sample())
    times = []
    for _ in range(updates):
        start = time.perf_counter()
        update(sample())
        times.append(time.perf_counter() - start)
    return 1.0 / statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--methods", nargs="+", default=[*AGENT_METHODS, "srtd_pretrain"])
    parser.add_argument("--updates", type=int, default=30, help="timed updates per method (median taken)")
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--batch", type=int, default=None, help="override the paper batch sizes (1280; SRTD 2048)")
    parser.add_argument("--output-dir", type=Path, default=RESULTS, help="where the JSON goes")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    data = synthetic_transitions(20_000)
    rows = []
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        for name in args.methods:
            torch.manual_seed(0)
            if name == "srtd_pretrain":
                cfg = compose("train", overrides=["method=srtd", "scale=paper"])
                batch = args.batch or int(cfg.scale.embedding.batch_size)
                learner = EmbeddingLearner(observation_dim=OBS, action_dim=ACT, n=int(cfg.method.n),
                                           **cfg.method.embedding)
                windows = synthetic_windows(batch, n=int(cfg.method.n))
                rate = time_updates(learner.update, lambda w=windows: w, updates=args.updates, warmup=args.warmup)
            else:
                cfg = compose("train", overrides=[f"method={name}", "scale=paper", "seed=0"])
                batch = args.batch or int(cfg.scale.train.batch_size)
                method = build_method(cfg, observation_dim=OBS, context_dim=TASKS, action_dim=ACT, normalizer=None)
                buffer = memmap_buffer(data, batch_size=batch, seed=0)
                rate = time_updates(method.update, buffer.sample, updates=args.updates, warmup=args.warmup)
            rows.append({"method": name, "batch": batch, "updates_per_s": rate})
            print(f"{name:<16} batch {batch:>5}  {rate:8.2f} updates/s", flush=True)
    base = next((r["updates_per_s"] for r in rows if r["method"] == "td3bc"), None)
    print("\n| method | batch | updates/s | vs TD3+BC |\n|---|---|---|---|")
    for row in rows:
        row["vs_td3bc"] = row["updates_per_s"] / base if base else None
        ratio = f"{row['vs_td3bc']:.3f}x" if base else "n/a"
        print(f"| {row['method']} | {row['batch']} | {row['updates_per_s']:.2f} | {ratio} |")
    stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    args.output_dir.mkdir(parents=True, exist_ok=True)
    out = args.output_dir / f"throughput-{stamp}.json"
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(json.dumps({
        "rows": rows, "threads": args.threads, "updates": args.updates, "cpu_count": os.cpu_count(),
        "machine": platform.processor() or platform.machine(), "package_versions": package_versions(), "date": stamp,
    }, indent=2))
    tmp.replace(out)
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
