"""Training speed when processes share the cores: alone, two side by side, and beside a SAC collection.

Each training process runs the project's fused TD3+BC step (``conf/method/td3bc``, the paper's
3x256 networks) on the synthetic MT10-shaped data of ``throughput.py``, with sampling in the loop,
at each ``--batches`` size (256 is ``scale=small``'s, 1280 the paper's). Two settings of the OpenMP
runtime are compared, and any spin counts asked for, each in fresh processes:

* ``spin``: PyTorch's own defaults, as every command ran before ``srtd_torchrl.threads``: a thread
  per core and idle threads that spin (``GOMP_SPINCOUNT=300000``, libgomp's count when no policy is
  set);
* ``package``: what the commands set now: ``OMP_WAIT_POLICY=PASSIVE`` and ``threads=auto``;
* ``spin<N>`` for each ``--spin-counts N``: ``GOMP_SPINCOUNT=N`` and ``threads=auto``, idle threads
  that spin ``N`` turns before they sleep (what a user's ``GOMP_SPINCOUNT`` gives every command).

Scenarios, timed in interleaved rounds (every cell once per round; the median round is reported):

* ``alone``: one training process;
* ``pair``: two of them side by side, each with ``auto`` threads (two seeds in two terminals; the
  slower of the two is reported);
* ``pair_launcher``: the same two as jobs of ``hydra/launcher=local_parallel`` (``n_jobs=2``), each
  with half the cores. Under both settings: joblib sets ``OMP_NUM_THREADS`` to that share in its
  workers, which PyTorch's default reads, and ``threads=auto`` gives the same in any launcher;
* ``beside_collection``: one beside ``srtd-collect behavior=sac`` on reach-v3 (real SB3 SAC
  training, with the same setting), timed once the collector has written a checkpoint past SAC's
  ``learning_starts``, so it is training.

Each process's OpenMP environment is its setting's alone (the workers are fresh interpreters,
started with it), whatever this script's own process has. Idle processes wait on a pipe (the
collector is stopped with SIGSTOP), so only the cell being timed computes. The target of
``benchmarks/README.md``: under ``package``, every process of a pair keeps at least 40% of the
speed it has alone. Prints a table and writes
``benchmarks/results/contention-<date>.json``.

    python benchmarks/contention.py                     # batches 256 and 1280, 3 rounds: about 8 minutes
    python benchmarks/contention.py --batches 256 --rounds 1 --seconds 3
    python benchmarks/contention.py --scenarios alone pair --spin-counts 100 300 1000
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shlex
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

# torch before srtd_torchrl on purpose: a worker's OpenMP policy is its setting's environment alone, and the
# package's import, which would set the passive policy, then only warns that it came too late; that is expected here
warnings.filterwarnings("ignore", message="srtd_torchrl was imported after torch")
import torch
from flops import cpu_model
from hydra import initialize_config_module
from throughput import build_row, synthetic_transitions, timed_block

from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.threads import set_threads, usable_cores
from srtd_torchrl.versions import package_versions

RESULTS = Path(__file__).resolve().parent / "results"
SETTINGS = {  # name -> (OpenMP environment, threads of a process alone or of a pair in two terminals)
    "spin": ({"GOMP_SPINCOUNT": "300000"}, "cores"),
    "package": ({"OMP_WAIT_POLICY": "PASSIVE"}, "auto"),
}
SCENARIOS = ("alone", "pair", "pair_launcher", "beside_collection")
OPENMP_VARIABLES = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
COLLECTOR_TASK = "reach-v3"
REPLY = "contention-worker: "  # marks a worker's replies among what its libraries print (TorchRL logs to stdout)


def serve(batch: int) -> None:
    """A worker: build and warm the step, say ``ready``, then time one block per ``<threads> <seconds>`` line."""
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        update, sample, _ = build_row("td3bc", synthetic_transitions(50 * 200 * 10), batch, torch.device("cpu"))
    for _ in range(3):
        update(sample())
    print(REPLY + "ready", flush=True)
    for line in sys.stdin:
        threads, seconds = line.split()
        used = set_threads(threads if threads == "auto" else int(threads))
        rate = timed_block(update, sample, seconds=float(seconds), device=torch.device("cpu"))
        print(REPLY + json.dumps({"updates_per_s": rate, "threads": used}), flush=True)


def openmp_env(variables: dict[str, str]) -> dict[str, str]:
    """This process's environment with its OpenMP variables replaced by a setting's ``variables``."""
    env = {k: v for k, v in os.environ.items() if k not in OPENMP_VARIABLES}
    return env | variables


def with_spin_counts(counts: list[int]) -> dict[str, tuple[dict[str, str], str]]:
    """:data:`SETTINGS` and a ``spin<N>`` setting per count: idle threads spin ``N`` turns, then sleep."""
    return SETTINGS | {f"spin{n}": ({"GOMP_SPINCOUNT": str(n)}, "auto") for n in counts}


class Worker:
    """One training process of a setting; idle (blocked on its pipe) unless asked to time a block."""

    def __init__(self, setting: str, batch: int, variables: dict[str, str]) -> None:
        self._process = subprocess.Popen([sys.executable, __file__, "--serve", str(batch)], env=openmp_env(variables),
                                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        if self._reply() != "ready":
            raise RuntimeError(f"a {setting} worker at batch {batch} failed to start")

    def start(self, threads: str, seconds: float) -> None:
        self._process.stdin.write(f"{threads} {seconds}\n")
        self._process.stdin.flush()

    def _reply(self) -> str:
        for line in self._process.stdout:
            if line.startswith(REPLY):
                return line.removeprefix(REPLY).strip()
        raise RuntimeError(f"a worker died (exit {self._process.wait()})")

    def result(self) -> dict:
        return json.loads(self._reply())

    def close(self) -> None:
        self._process.stdin.close()
        self._process.wait()


class Collector:
    """``srtd-collect behavior=sac`` on one task, stopped (SIGSTOP) except while a cell beside it is timed."""

    def __init__(self, setting: str, root: Path, threads: str, variables: dict[str, str]) -> None:
        state = root / ".collect" / "mt10" / COLLECTOR_TASK / "sac-seed0" / "state.json"
        overrides = [f"data_root={root}", "behavior=sac", "scale=small", f"tasks={COLLECTOR_TASK}", "qualities=MR",
                     f"threads={threads}", "scale.sac.total_steps=10000000", "scale.sac.checkpoint_every=300",
                     "scale.sac.hyperparameters.learning_starts=200", "hydra.run.dir=" + str(root / "hydra")]
        self._process = subprocess.Popen([sys.executable, "-m", "data_collection.collect", *overrides],
                                         env=openmp_env(variables), stdout=subprocess.DEVNULL,
                                         stderr=subprocess.DEVNULL)
        while not state.exists():  # its first checkpoint is past learning_starts: SAC is training
            if self._process.poll() is not None:
                raise RuntimeError(f"the {setting} collector exited ({self._process.returncode}) before training")
            time.sleep(0.2)
        self.pause()

    def pause(self) -> None:
        self._process.send_signal(signal.SIGSTOP)

    def resume(self) -> None:
        self._process.send_signal(signal.SIGCONT)

    def close(self) -> None:
        self._process.kill()
        self._process.wait()


def time_cell(scenario: str, workers: list[Worker], collector: Collector, *, threads: str, cores: int,
              seconds: float) -> float:
    """The slowest timed process's updates/s in one scenario."""
    if scenario == "alone":
        timed = workers[:1]
    elif scenario == "beside_collection":
        timed = workers[:1]
        collector.resume()
        time.sleep(0.5)  # the collector back in its stride before the block starts
    else:
        timed = workers
        if scenario == "pair_launcher":  # joblib's workers have OMP_NUM_THREADS=cores // n_jobs, as auto has
            threads = str(max(cores // 2, 1))
    for worker in timed:
        worker.start(threads, seconds)
    rates = [worker.result()["updates_per_s"] for worker in timed]
    if scenario == "beside_collection":
        collector.pause()
    return min(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batches", type=int, nargs="+", default=[256, 1280])
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median reported)")
    parser.add_argument("--seconds", type=float, default=5.0, help="timed seconds per cell per round")
    parser.add_argument("--scenarios", nargs="+", choices=SCENARIOS, default=list(SCENARIOS))
    parser.add_argument("--spin-counts", type=int, nargs="*", default=[], metavar="N",
                        help="also time spin<N>: GOMP_SPINCOUNT=N (idle threads spin N turns, then sleep)")
    parser.add_argument("--output-dir", type=Path, default=RESULTS, help="where the JSON goes")
    parser.add_argument("--serve", type=int, help=argparse.SUPPRESS)  # a worker's batch (internal)
    args = parser.parse_args()
    if args.serve is not None:
        return serve(args.serve)
    if any(n < 0 for n in args.spin_counts):
        parser.error(f"--spin-counts: got {args.spin_counts}, expected counts >= 0")
    cores = usable_cores()
    settings = {name: (variables, threads if threads == "auto" else str(cores))  # the threads argument, resolved
                for name, (variables, threads) in with_spin_counts(args.spin_counts).items()}
    print(f"CPU: {cpu_model()}, {cores} usable cores; scenarios {', '.join(args.scenarios)}", flush=True)
    rates: dict[tuple[str, int, str], list[float]] = {}
    with tempfile.TemporaryDirectory(prefix="contention-") as scratch:
        workers = {(s, b): [Worker(s, b, variables), Worker(s, b, variables)]
                   for s, (variables, _) in settings.items() for b in args.batches}
        collectors = {}
        if "beside_collection" in args.scenarios:
            collectors = {s: Collector(s, Path(scratch) / s, threads, variables)
                          for s, (variables, threads) in settings.items()}
        try:
            for round_ in range(args.rounds):
                for batch in args.batches:
                    for scenario in args.scenarios:
                        for setting, (_, threads) in settings.items():
                            rate = time_cell(scenario, workers[setting, batch], collectors.get(setting),
                                             threads=threads, cores=cores, seconds=args.seconds)
                            rates.setdefault((setting, batch, scenario), []).append(rate)
                print(f"round {round_ + 1}/{args.rounds} done", flush=True)
        finally:
            for pair in workers.values():
                for worker in pair:
                    worker.close()
            for collector in collectors.values():
                collector.close()
    rows = []
    for batch in args.batches:
        for scenario in args.scenarios:
            row = {"batch": batch, "scenario": scenario}
            for setting in settings:
                median = statistics.median(rates[setting, batch, scenario])
                alone = statistics.median(rates[setting, batch, "alone"]) if "alone" in args.scenarios else None
                row[setting] = {"updates_per_s": median, "rounds": rates[setting, batch, scenario],
                                "of_alone": median / alone if alone else None}
            rows.append(row)
    print("\n| batch | scenario | " + " | ".join(f"{s}: updates/s | of its alone" for s in settings) + " |")
    print("|---|---|" + "---|---|" * len(settings))
    for row in rows:
        cells = [f"{row[s]['updates_per_s']:.1f} | " + (f"{row[s]['of_alone']:.0%}" if row[s]["of_alone"] else "")
                 for s in settings]
        print(f"| {row['batch']} | {row['scenario']} | " + " | ".join(cells) + " |")
    stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    args.output_dir.mkdir(parents=True, exist_ok=True)
    out = args.output_dir / f"contention-{stamp}.json"
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(json.dumps({"rows": rows, "settings": {k: v[0] for k, v in settings.items()}, "cores": cores,
                               "rounds": args.rounds, "seconds": args.seconds, "cpu": cpu_model(),
                               "machine": platform.machine(), "package_versions": package_versions(),
                               "date": stamp,
                               "command": "python benchmarks/contention.py " + shlex.join(sys.argv[1:])}, indent=2))
    tmp.replace(out)
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
