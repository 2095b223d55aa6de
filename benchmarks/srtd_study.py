"""The SRTD study (issue #35): SRTD against one-hot TD3+BC, one suspect per cell, on one agent budget.

Each cell is a method plus the overrides that test one suspect (embedding budget, observation
normalization, conditioning). Every (mix, cell, seed) is one ``srtd-train`` run in its own folder
``OUT/<mix>/<cell>/seed<k>``: a rerun of this command skips finished runs and resumes unfinished
ones from their checkpoints, so the study survives being stopped. ``--jobs`` runs go at once, each
with its share of the cores (``OMP_NUM_THREADS``).

The table gives, per mix and cell: the mean ± 95% t-interval over seeds (the paper's statistic),
the IQM over (seed, task) scores with rliable's stratified-bootstrap interval, the probability
that the cell improves on ``--baseline`` (rliable's P(X > Y) over tasks, with its interval), and
the embedding diagnostics (task probe accuracy from ``z``; the copycat R² of ``a_{t-1}``).
rliable comes with the ``study`` extra (``pip install -e ".[study]"``).

    python benchmarks/srtd_study.py --out runs/study --data-root data --mixes me10 --seeds 0 1 2 3 4
    python benchmarks/srtd_study.py --out runs/study --cells td3bc srtd_e30 --skip-train   # tabulate only

The datasets must exist (``srtd-collect behavior=scripted scale=small 'qualities=[MR,RP,ME]'``).

A table pools only runs this command would have trained: a finished run trained to another budget, under
other settings (an edited cell, another ``--alpha``) or, within a mix, on other datasets than its row's other
runs (a store recollected with another behaviour) stops the tabulation with the file and what differs. The
header's data source is the one the runs recorded.
"""

from __future__ import annotations

import srtd_torchrl  # noqa: F401  (first: the package's OpenMP wait policy, before flops.py loads torch)

# isort: split
import argparse
import datetime
import json
import os
import shlex
import subprocess
import sys
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from flops import cpu_model  # benchmarks/flops.py, beside this script
from hydra import compose, initialize_config_module
from omegaconf import DictConfig
from tqdm import tqdm

from srtd_torchrl.atomic import write_text_atomic
from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.evaluation.stats import mean_ci95
from srtd_torchrl.evaluation.summarize import data_name, one_store
from srtd_torchrl.threads import usable_cores
from srtd_torchrl.train import updates_for
from srtd_torchrl.trainers.run_identity import config_differences

HERE = Path(__file__).resolve().parent
RESULTS = "results.json"

NONE = "scale.train.normalize_observations=none"  # the cells without a normalization suffix: none, not the default
GLOBAL = "scale.train.normalize_observations=global"  # the "+norm_global" cells
SRTD_E30 = ["method=srtd", "scale.embedding.epochs=30"]
CELLS: dict[str, list[str]] = {
    # the baseline, and the authors' per-task z-scoring of its observations (std + 1e-3)
    "td3bc": ["method=td3bc", NONE],
    "td3bc+norm_task": ["method=td3bc", "scale.train.normalize_observations=per_task"],
    "td3bc+norm_global": ["method=td3bc", GLOBAL],
    # suspect 1, the embedding budget: 3 epochs (the old Table 1 runs), 30, 300 (the paper's)
    "srtd_e3": ["method=srtd", "scale.embedding.epochs=3", NONE],
    "srtd_e30": ["method=srtd", "scale.embedding.epochs=30", NONE],
    "srtd_e300": ["method=srtd", "scale.embedding.epochs=300", NONE],
    # suspect 2: the authors' SRTD agent z-scores observations with one mean and std over all tasks
    "srtd_e3+norm_global": ["method=srtd", "scale.embedding.epochs=3", GLOBAL],
    "srtd_e30+norm_global": [*SRTD_E30, GLOBAL],
    "srtd_e300+norm_global": ["method=srtd", "scale.embedding.epochs=300", GLOBAL],
    # the embedding's products in bfloat16 (method.stages.embedding.precision): the same agent, a faster stage
    "srtd_e30+norm_global+bf16": [*SRTD_E30, GLOBAL, "method.stages.embedding.precision=bf16"],
    "srtd_id_e30": ["method=srtd_id", "scale.embedding.epochs=30", NONE],
    # suspect 4, what z gives the agent: one-hot ++ z, and each task's mean z as a constant code
    "srtd_e30+one_hot_z": ["method=srtd", "scale.embedding.epochs=30", "method.conditioning=one_hot_embedding", NONE],
    "srtd_e30+task_mean_z": ["method=srtd", "scale.embedding.epochs=30", "method.conditioning=task_mean_embedding",
                             NONE],
    # suspect 4 again, with the normalization every method now has by default
    "srtd_e30+norm_global+one_hot_z": [*SRTD_E30, "method.conditioning=one_hot_embedding", GLOBAL],
    "srtd_e30+norm_global+task_mean_z": [*SRTD_E30, "method.conditioning=task_mean_embedding", GLOBAL],
    # the lead suspect 4 gave: z's task identity kept and its per-step part averaged away, with no task id
    "srtd_e30+norm_global+episode_mean_z": [*SRTD_E30, "method.conditioning=episode_mean_embedding", GLOBAL],
    # suspect 5, the z-conditioned agent as a policy per kind of episode: trained on each episode's mean z, told
    # online to act as its task's top 20% episodes by return did; its control, told the mean of all its episodes
    "srtd_e30+norm_global+elite_z": [*SRTD_E30, "method.conditioning=task_elite_embedding", GLOBAL],
    "srtd_e30+norm_global+episode_code_z": [*SRTD_E30, "method.conditioning=task_elite_embedding",
                                            "method.elite_fraction=1.0", GLOBAL],
    # suspect 5's question of z: the same steering with no z, one-hot TD3+BC told the elite episodes' return rank
    "td3bc+norm_global+return_rank": ["method=td3bc", "method.conditioning=one_hot_return_rank", GLOBAL],
    # and whether z adds to that label: the id, the rank and the episode code, all steered to the same elite
    "srtd_e30+norm_global+return_rank_z": [*SRTD_E30, "method.conditioning=one_hot_return_rank_embedding", GLOBAL],
    # the elite code with no task id online: the code of the task the agent's running mean z is nearest
    "srtd_e30+norm_global+nearest_elite_z": [*SRTD_E30, "method.conditioning=nearest_elite_embedding", GLOBAL],
}


def run_dir(out: Path, mix: str, cell: str, seed: int) -> Path:
    return out / mix / cell / f"seed{seed}"


def train_overrides(args: argparse.Namespace, mix: str, cell: str, seed: int) -> list[str]:
    """The ``srtd-train`` overrides of one run of the study."""
    budget = [f"scale.train.updates.default={args.updates}", f"scale.train.eval_every={args.eval_every}"]
    return [f"dataset={mix}", *CELLS[cell], f"seed={seed}", f"scale={args.scale}",
            f"method.agent.loss.alpha={args.alpha}", *budget, f"data_root={args.data_root}", "logger=csv",
            f"hydra.run.dir={run_dir(args.out, mix, cell, seed)}",
            f"stage_cache={args.out / 'stage_cache'}",  # cells that differ only in the agent share the embedding
            *args.train_overrides]


def train_command(args: argparse.Namespace, mix: str, cell: str, seed: int) -> list[str]:
    return [sys.executable, "-m", "srtd_torchrl.train", *train_overrides(args, mix, cell, seed)]


def run_config(args: argparse.Namespace, mix: str, cell: str, seed: int) -> DictConfig:
    """The config ``srtd-train`` composes for one run of this command (Hydra's own settings aside)."""
    overrides = [o for o in train_overrides(args, mix, cell, seed) if not o.startswith("hydra.")]
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        return compose("train", overrides=overrides)


def trained_updates(path: Path) -> int | None:
    """The updates a run folder's ``results.json`` reports, None when it has none."""
    return json.loads(path.read_text())["updates"] if path.exists() else None


def job_order(mixes: list[str], cells: list[str], seeds: list[int], *, jobs: int) -> list[tuple[str, str, int]]:
    """Every (mix, cell, seed), ``jobs`` seeds at a time, each group through every cell. Runs that share an
    embedding (one mix and seed, cells that differ in the agent) are ``jobs`` places apart, so the later ones
    mostly find it in the stage cache (one that starts before its seed's first run has finished trains it
    again), and an interrupted study has every cell at the same seeds."""
    groups = [seeds[i:i + jobs] for i in range(0, len(seeds), jobs)]
    return [(mix, cell, seed) for group in groups for mix in mixes for cell in cells for seed in group]


def train_all(args: argparse.Namespace, jobs: list[tuple[str, str, int]]) -> list[str]:
    """Run every job not yet trained to its budget, ``--jobs`` at once; return the failures' log paths.

    A run trained to fewer updates than this command asks is trained further (``srtd-train`` resumes it); one
    whose folder holds other settings is refused by ``srtd-train`` itself and counted as a failure."""
    def unfinished(job: tuple[str, str, int]) -> bool:  # one trained to another budget is trained to this one
        done = trained_updates(run_dir(args.out, *job) / RESULTS)
        return done is None or done < updates_for(run_config(args, *job))

    todo = [job for job in jobs if unfinished(job)]
    env = {**os.environ, "OMP_NUM_THREADS": str(max(1, usable_cores() // args.jobs))}
    logs = args.out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    failures = []

    def one(job: tuple[str, str, int]) -> None:
        mix, cell, seed = job
        log = logs / f"{mix}-{cell}-seed{seed}.log"
        with log.open("a") as stream:
            code = subprocess.call(train_command(args, mix, cell, seed), stdout=stream, stderr=subprocess.STDOUT,
                                   env=env)
        if code:
            failures.append(str(log))

    with ThreadPoolExecutor(args.jobs) as pool, tqdm(total=len(todo), desc="study runs", unit="run") as bar:
        for _ in pool.map(one, todo):
            bar.update()
    return failures


METRICS = {  # --metric: what a cell's score is, and the factor from its rliable scale to the table's
    "success_last": ("MT10 success rate (%) at the last step", 100.0),  # the paper's
    "success_any": ("MT10 success rate (%) at any step", 100.0),  # Meta-World's definition
    "mean_return": ("MT10 mean evaluation return (the reward transform's scale)", 1.0),  # where success is at 0
}


def scores(result: dict[str, Any], metric: str = "success_last") -> list[float]:
    """Per-task scores of ``metric`` on rliable's scale (success as a fraction), in task order."""
    if metric == "success_last":  # the headline: success % at the last step on MT10
        per_task = result["headline"]["per_task"]
        return [per_task[task] / 100.0 for task in sorted(per_task)]
    return [result["per_task"][task][metric] for task in sorted(result["per_task"])]


def rliable_estimates(by_cell: dict[str, np.ndarray], baseline: str, reps: int, seed: int = 0
                      ) -> dict[str, dict[str, Any]]:
    """IQM and P(cell > baseline), each with rliable's stratified-bootstrap 95% interval (seeded resamples).

    Each estimate draws its own resamples from ``seed``, so a cell's interval is the same in any table,
    whatever other cells it is tabulated with and in whatever order."""
    try:
        from rliable import library as rly
        from rliable import metrics
    except ImportError:
        raise SystemExit('srtd_study: the table needs rliable: pip install -e ".[study]"') from None
    def estimate(scores: Any, metric: Any) -> tuple[Any, np.ndarray]:
        # rliable 1.2's StratifiedBootstrap draws its resamples from NumPy's global generator (its random_state
        # reaches only arch's unused one), so the global generator is seeded before each estimate
        np.random.seed(seed)
        point, interval = rly.get_interval_estimates({"cell": scores}, metric, reps=reps)
        return point["cell"], interval["cell"]

    out = {}
    for cell, scores in by_cell.items():
        point, interval = estimate(scores, lambda s: np.array([metrics.aggregate_iqm(s)]))
        out[cell] = {"iqm": float(point[0]), "iqm_ci": [float(v) for v in interval[:, 0]]}
        if cell != baseline and len(scores) and len(by_cell[baseline]):
            point, interval = estimate((scores, by_cell[baseline]), metrics.probability_of_improvement)
            out[cell]["p_improvement"] = float(point)
            out[cell]["p_improvement_ci"] = [float(v) for v in np.ravel(interval)]
    return out


def _mean(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return float(np.mean(known)) if known else None


def diagnostics_summary(results: list[dict[str, Any]]) -> dict[str, float | None] | None:
    """Seed means of what z carries (``embedding_diagnostics``), of what the agent's context carries where a
    conditioning makes it from z (``context_diagnostics``; z itself otherwise), and of how often the agent's
    online context lands nearest its own task's training centroid (``online_embedding``)."""
    found = [r for r in results if r.get("embedding_diagnostics")]
    if not found:
        return None
    z = [r["embedding_diagnostics"] for r in found]
    context = [r.get("context_diagnostics") or r["embedding_diagnostics"] for r in found]
    return {"probe_z": _mean([d["task_probe_accuracy"]["z"] for d in z]),
            "copycat_r2": _mean([d["copycat_r2"] for d in z]),
            "probe_context": _mean([d["task_probe_accuracy"]["z"] for d in context]),
            "copycat_context": _mean([d["copycat_r2"] for d in context]),
            "online_own": _mean([(r.get("online_embedding") or {}).get("mean_nearest_is_own") for r in found])}


def checked_result(args: argparse.Namespace, mix: str, cell: str, seed: int) -> dict[str, Any] | None:
    """A finished run's ``results.json``, refused (``SystemExit`` naming the file) unless this command would
    have trained it: the same settings (read in today's keys) and the same update budget."""
    path = run_dir(args.out, mix, cell, seed) / RESULTS
    if not path.exists():
        return None
    result = json.loads(path.read_text())
    cfg = run_config(args, mix, cell, seed)
    if result["updates"] != updates_for(cfg):
        raise SystemExit(f"srtd_study: {path}: key 'updates': the run trained {result['updates']} updates, this "
                         f"command's cell has {updates_for(cfg)}; tabulate it with --updates {result['updates']}, or "
                         "train it to this budget (the command without --skip-train trains a shorter run further)")
    changed = config_differences(result["config"], cfg)
    if changed:
        raise SystemExit(f"srtd_study: {path}: the run is not this command's {cell} (" + "; ".join(changed)
                         + "); tabulate it with the options that trained it, or train this cell into another --out")
    return result


def table(args: argparse.Namespace, mix: str) -> dict[str, Any]:
    found = {(cell, seed): checked_result(args, mix, cell, seed) for cell in args.cells for seed in args.seeds}
    found = {job: result for job, result in found.items() if result is not None}
    try:
        sources = one_store({run_dir(args.out, mix, *job) / RESULTS: result for job, result in found.items()})
    except SrtdError as err:
        raise SystemExit(f"srtd_study: {err}") from None
    results: dict[str, list[dict[str, Any]]] = {}
    for (cell, _), result in found.items():
        results.setdefault(cell, []).append(result)
    unit = METRICS[args.metric][1]
    by_cell = {cell: np.array([scores(r, args.metric) for r in rs]) for cell, rs in results.items()}
    estimates = rliable_estimates(by_cell, args.baseline, args.reps) if args.baseline in by_cell else {}
    cells = {}
    for cell, rs in results.items():
        values = [unit * float(np.mean(per_task)) for per_task in by_cell[cell]]  # each seed's mean over tasks
        mean, half = mean_ci95(values)
        cells[cell] = {"seeds": [r["seed"] for r in rs], "mean": mean, "ci95": half,
                       "values": values,
                       "embedding_epochs": rs[0]["config"]["scale"]["embedding"]["epochs"]
                       if rs[0]["config"]["method"]["conditioning"] != "one_hot" else None,
                       "train_wall_time_s": sum(r["train_wall_time_s"] for r in rs),
                       "sources": sorted({r.get("source", "unrecorded") for r in rs}),  # which code trained them
                       **estimates.get(cell, {}),
                       "diagnostics": diagnostics_summary(rs)}
    store = next((data_name(r["datasets"]) for r in found.values() if "datasets" in r), None)
    return {"mix": mix, "behavior_sources": sources, "data": store, "cells": cells}


def _runs(count: int) -> str:
    return f"{count} run" if count == 1 else f"{count} runs"


def markdown(report: dict[str, Any]) -> str:
    data = " and ".join(report["behavior_sources"]) + " data" + (f" ({report['data_note']})"
                                                                 if report["data_note"] else "")
    title, unit = METRICS[report.get("metric", "success_last")]
    digits = 1 if unit == 100.0 else 3  # success in % to a tenth; a return to three places
    lines = [f"SRTD study: {title}; {data} at "
             f"scale={report['scale']}, {report['updates']} agent updates, alpha {report['alpha']}, "
             f"seeds {report['seeds']}, {report['date']}. IQM and P(cell > {report['baseline']}) from rliable "
             f"({report['reps']} stratified-bootstrap resamples, 95% intervals); probe z: held-out task accuracy "
             "from z; copycat: R² of a_{t-1} from z; the same two of the agent's context, where its conditioning "
             "makes it from z; online own: the share of the final evaluation's steps whose online context is "
             "nearest its own task's training centroid.", "",
             f"Machine: {report['machine']}. Success rates, not timings: {_runs(report['jobs'])} at a time shared "
             "the cores.", "", f"Command: `{report['command']}`"
             + (" (it tabulates finished runs; the same command without --skip-train trains them)"
                if report["tabulated_only"] else ""), ""]
    for row in report["rows"]:
        lines += [f"**{row['mix']}**" + (f" (data {row['data']})" if row.get("data") else ""), "",
                  "| cell | mean ± 95% CI | n | IQM [95% CI] | P(> baseline) [95% CI] | probe z | copycat "
                  "| probe context | copycat context | online own |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for cell, c in row["cells"].items():
            iqm = (f"{unit * c['iqm']:.{digits}f} [{unit * c['iqm_ci'][0]:.{digits}f}, "
                   f"{unit * c['iqm_ci'][1]:.{digits}f}]" if "iqm" in c else "")
            prob = (f"{c['p_improvement']:.2f} [{c['p_improvement_ci'][0]:.2f}, {c['p_improvement_ci'][1]:.2f}]"
                    if "p_improvement" in c else "")
            diag = c["diagnostics"] or {}
            shares = [_share(diag.get(key), percent=key not in ("copycat_r2", "copycat_context"))
                      for key in ("probe_z", "copycat_r2", "probe_context", "copycat_context", "online_own")]
            lines.append(f"| {cell} | {c['mean']:.{digits}f} ± {c['ci95']:.{digits}f} | {len(c['seeds'])} | {iqm} | "
                         f"{prob} | "
                         + " | ".join(shares) + " |")
        lines += ["", "Per seed: " + "; ".join(
            f"{cell} {', '.join(f'{v:.{digits - 1}f}' for v in c['values'])}" for cell, c in row["cells"].items())
            + "."]
        mixed = [cell for cell, c in row["cells"].items() if len(c["sources"]) > 1]
        if mixed:  # results.json records the package's source fingerprint (runs before it: "unrecorded")
            lines += ["", f"Trained by more than one version of the package's source: {', '.join(mixed)}."]
        lines.append("")
    return "\n".join(lines)


def _share(value: float | None, *, percent: bool = False) -> str:
    if value is None:
        return ""
    return f"{100 * value:.0f}%" if percent else f"{value:.2f}"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="folder of the study's runs and its table")
    parser.add_argument("--data-root", type=Path, default=Path("data"), help="the dataset store")
    parser.add_argument("--mixes", nargs="+", default=["me10"])
    parser.add_argument("--cells", nargs="+", default=list(CELLS), choices=list(CELLS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--baseline", default="td3bc", choices=list(CELLS))
    parser.add_argument("--scale", default="small")
    parser.add_argument("--behavior", default=None,
                        help="a note on the data for the table's header, beside the source its runs recorded")
    parser.add_argument("--metric", default="success_last", choices=list(METRICS),
                        help="each run's score: success at the last step (the paper's), at any step, or the mean "
                             "evaluation return (for data whose agents all stay at 0 success)")
    parser.add_argument("--updates", type=int, default=10000, help="agent updates of every run")
    parser.add_argument("--eval-every", type=int, default=5000)
    parser.add_argument("--alpha", type=float, default=0.25, help="TD3+BC's alpha for every cell (README, Table 1)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at once")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap resamples")
    parser.add_argument("--train-overrides", nargs="*", default=[], help="extra srtd-train overrides")
    parser.add_argument("--skip-train", action="store_true", help="only tabulate the finished runs")
    parser.add_argument("--name", default=None, help="the table's file stem (default: srtd-study-<date>)")
    args = parser.parse_args(argv)
    args.out, args.data_root = args.out.resolve(), args.data_root.resolve()
    return args


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    jobs = job_order(args.mixes, args.cells, args.seeds, jobs=args.jobs)
    failures = [] if args.skip_train else train_all(args, jobs)
    rows = [table(args, mix) for mix in args.mixes]
    report = {"metric": args.metric, "behavior_sources": sorted({s for row in rows for s in row["behavior_sources"]}),
              "data_note": args.behavior, "scale": args.scale, "updates": args.updates, "alpha": args.alpha,
              "seeds": args.seeds, "baseline": args.baseline, "reps": args.reps, "jobs": args.jobs,
              "machine": f"{cpu_model()}, {usable_cores()} usable cores", "tabulated_only": args.skip_train,
              "date": datetime.date.today().isoformat(),
              "command": "python benchmarks/srtd_study.py " + shlex.join(sys.argv[1:] if argv is None else argv),
              "rows": rows, "failed_runs": failures}
    text = markdown(report)
    print("\n" + text)
    name = args.name or f"srtd-study-{report['date']}"
    write_text_atomic(args.out / f"{name}.md", text)
    write_text_atomic(args.out / f"{name}.json", json.dumps(report, indent=2))
    print(f"wrote {args.out / name}.md and .json")
    if failures:
        raise SystemExit(f"srtd_study: {len(failures)} runs failed; see {failures}")


if __name__ == "__main__":
    main()
