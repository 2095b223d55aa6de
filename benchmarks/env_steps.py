"""Env steps/s of every MT10 and drone task, the wall time of one MT10 evaluation, and two start-up costs.

It also times MT10's evaluation of a paper-sized actor (TD3+BC's 3x256 MLP, untrained) on one PyTorch
thread and on all of this process's, in alternate rounds (the evaluator's ``threads``, default 1).

The start-up costs are the ones the package removes:

* getting MT10's configurations (``srtd_torchrl.envs.metaworld_configurations``): the seconds to
  get the 50 configurations of each MT10 task drawn by Meta-World (what every process paid
  before they were kept on disk), then read back from the kept files as the next process does;
* making MT10's envs (``srtd_torchrl.envs.metaworld_models``): the seconds to make one env of
  each task as Meta-World does (``ALL_V3_ENVIRONMENTS[task]()``, a compile of its XML each time),
  then on a copy of the compiled model, the first time in a process (which compiles) and after.

Random actions, one env at a time, after a warm-up episode. Prints a table and writes
``benchmarks/results/env_steps-<date>.json``.

    python benchmarks/env_steps.py                 # 1000 steps per task, a 10-episode MT10 evaluation
    python benchmarks/env_steps.py --steps 200 --eval-episodes 1 --thread-rounds 2
"""

from __future__ import annotations

import srtd_torchrl  # noqa: F401  (first: the package's OpenMP wait policy, as training has it, before torch loads)

# isort: split
import argparse
import datetime
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path
from unittest import mock

import metaworld
import numpy as np
import torch
from tensordict.nn import TensorDictModule

from srtd_torchrl.conditioning import OneHotConditioning
from srtd_torchrl.envs import get_suite
from srtd_torchrl.envs.metaworld_configurations import CACHE_VARIABLE, task_configurations
from srtd_torchrl.envs.metaworld_models import compiled_model, new_metaworld_env
from srtd_torchrl.evaluation import SuiteEvaluator
from srtd_torchrl.modules import make_deterministic_actor
from srtd_torchrl.versions import package_versions

RESULTS = Path(__file__).resolve().parent / "results"


def evaluation_seconds_by_threads(evaluator: SuiteEvaluator, rounds: int) -> dict[int, list[float]]:
    """Seconds of ``evaluator``'s evaluation (MT10's) of an untrained TD3+BC actor (3x256) per round, by its
    PyTorch threads: one, and this process's count; each first in turn, after a warm-up evaluation."""
    actor = make_deterministic_actor(observation_dim=39, context_dim=10, action_dim=4)
    context = OneHotConditioning(num_tasks=10).online()
    counts = sorted({1, torch.get_num_threads()})
    evaluator.evaluate(actor, context)
    seconds: dict[int, list[float]] = {n: [] for n in counts}
    for r in range(rounds):
        for n in counts if r % 2 == 0 else counts[::-1]:
            evaluator.threads = n
            start = time.perf_counter()
            evaluator.evaluate(actor, context)
            seconds[n].append(time.perf_counter() - start)
    return seconds


def steps_per_second(env, steps: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    shape = env.action_space.shape
    start, done = time.perf_counter(), 0
    while done < steps:
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, shape).astype(np.float32))
        done += 1
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def configuration_seconds(suite_name: str) -> dict[str, float]:
    """Seconds to get every task's configurations drawn (and kept, in a fresh folder), then read back."""
    tasks = get_suite(suite_name).tasks
    seconds = {}
    with tempfile.TemporaryDirectory() as folder, mock.patch.dict(os.environ, {CACHE_VARIABLE: folder}):
        for how in ("drawn_s", "read_s"):
            task_configurations.cache_clear()  # as a new process
            start = time.perf_counter()
            for task in tasks:
                task_configurations(task)
            seconds[how] = time.perf_counter() - start
    task_configurations.cache_clear()
    return seconds


def construction_seconds(suite_name: str) -> dict[str, float]:
    """Seconds to make one Meta-World env of each task: Meta-World's way, then on copies (first time, and after)."""
    tasks = get_suite(suite_name).tasks

    def seconds_to_make(make) -> float:
        start = time.perf_counter()
        for task in tasks:
            make(task).close()
        return time.perf_counter() - start

    metaworld_s = seconds_to_make(lambda task: metaworld.env_dict.ALL_V3_ENVIRONMENTS[task]())
    compiled_model.cache_clear()  # as a new process
    first_copy_s = seconds_to_make(new_metaworld_env)
    return {"metaworld_s": metaworld_s, "first_copy_s": first_copy_s, "copy_s": seconds_to_make(new_metaworld_env)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--eval-episodes", type=int, default=10, help="episodes per task of the timed MT10 evaluation")
    parser.add_argument("--thread-rounds", type=int, default=6,
                        help="alternate rounds of the actor's evaluation on one thread and on all")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    args = parser.parse_args()
    rows = []
    for suite_name in ("mt10", "drone"):
        suite = get_suite(suite_name)
        for task in suite.tasks:
            env = suite.make_env(task)
            steps_per_second(env, min(200, args.steps))  # warm-up
            rate = steps_per_second(env, args.steps)
            rows.append({"suite": suite_name, "task": task, "steps_per_s": rate})
            print(f"{suite_name:<6} {task:<26} {rate:9.0f} steps/s", flush=True)
    zero = TensorDictModule(lambda obs, ctx: torch.zeros(obs.shape[0], 4), ["observation", "task_context"], ["action"])
    evaluator = SuiteEvaluator("mt10", episodes_per_task=args.eval_episodes)
    start = time.perf_counter()
    evaluator.evaluate(zero, OneHotConditioning(num_tasks=10).online())
    eval_seconds = time.perf_counter() - start
    by_threads = evaluation_seconds_by_threads(evaluator, args.thread_rounds)  # the same envs
    configurations = configuration_seconds("mt10")
    construction = construction_seconds("mt10")
    print("\n| suite | task | env steps/s |\n|---|---|---|")
    for row in rows:
        print(f"| {row['suite']} | {row['task']} | {row['steps_per_s']:.0f} |")
    print(f"\nMT10 evaluation, {args.eval_episodes} episodes x 10 tasks x 200 steps: {eval_seconds:.1f} s")
    print(f"\n| the actor's MT10 evaluation, {args.eval_episodes} episodes per task | seconds, median | range |"
          "\n|---|---|---|")
    for n, values in by_threads.items():
        print(f"| {n} PyTorch thread{'s' if n > 1 else ''} | {statistics.median(values):.2f} | "
              f"{min(values):.2f}-{max(values):.2f} |")
    print(f"MT10's configurations: drawn {configurations['drawn_s']:.2f} s, read from the kept files "
          f"{configurations['read_s']:.3f} s ({configurations['drawn_s'] / configurations['read_s']:.0f}x)")
    print(f"MT10's envs, one per task: Meta-World's way {construction['metaworld_s']:.2f} s, on copies of compiled "
          f"models {construction['first_copy_s']:.2f} s the first time in a process, {construction['copy_s']:.2f} s "
          f"after ({construction['metaworld_s'] / construction['copy_s']:.0f}x)")
    stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    args.output_dir.mkdir(parents=True, exist_ok=True)
    out = args.output_dir / f"env_steps-{stamp}.json"
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(json.dumps({"rows": rows, "mt10_eval_seconds": eval_seconds,
                               "mt10_actor_eval_seconds_by_threads": by_threads,
                               "mt10_configuration_seconds": configurations, "mt10_construction_seconds": construction,
                               "eval_episodes": args.eval_episodes,
                               "steps": args.steps, "cpu_count": os.cpu_count(), "machine": platform.machine(),
                               "package_versions": package_versions(), "date": stamp}, indent=2))
    tmp.replace(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
