"""A CPU-sized reproduction of the paper's main Table 1 (MT10 success rate, mean ± 95% CI).

Three stages, each a real command of the package, each resumable (rerun the same command
after an interruption and finished work is kept; stopping the script with Ctrl-C or SIGTERM
also stops the command it runs and that command's launcher workers):

1. ``srtd-collect`` the MT10 datasets at ``--scale`` with the ``--behavior`` source
   (``scripted``: fast, the default here; ``sac``: the paper's source, about 15-30 min of SB3 SAC
   per task on one core at ``scale=small``);
2. ``srtd-train -m`` over methods x mixes x seeds, named by override set, so a rerun resumes
   each job. ``--launcher local_parallel`` runs ``--jobs`` jobs at once through Hydra's joblib
   launcher (one torch thread each); ``--launcher slurm`` submits them through the submitit
   launcher (``pip install -e .[cluster]``; its settings are in ``conf/hydra/launcher/slurm.yaml``);
3. a Table-1-shaped table of the measured cells beside the paper's numbers
   (``paper_table1.json``), written as ``table1.md``, ``table1.json`` and a bar chart
   ``table1.png`` in ``--out`` (and copied to ``benchmarks/results/`` with the date).

    python benchmarks/reproduce_table1.py --out runs/table1                  # defaults below
    python benchmarks/reproduce_table1.py --out runs/table1 --updates 20000 --embedding-epochs 10
    python benchmarks/reproduce_table1.py --out runs/table1 --behavior sac --launcher slurm

Before any of it, every job's config is composed and checked (method and mix names, overrides,
each value's type and range), so a typo fails in seconds with status 2, not after the collection.

``--updates`` and ``--embedding-epochs`` shrink the training budget of ``--scale``; the
table's header states the budget that produced it. The sweep folder names each job by its overrides,
so it may hold other commands' jobs: the table counts only runs this command would have trained (the
same settings, budget and data source) and says how many it left out.
``--skip-collect --skip-train`` re-tabulates a finished sweep. Soft-Mod runs as ``softmod_td3bc`` (the
authors' code trains it with TD3+BC) unless ``--methods`` names ``softmod`` (CQL, the
appendix's choice, about 15x slower per update than ``softmod_td3bc`` on a CPU).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from hydra import compose, initialize_config_module  # noqa: E402
from hydra.errors import HydraException  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from srtd_torchrl.atomic import write_text_atomic  # noqa: E402
from srtd_torchrl.config import CONFIG_MODULE  # noqa: E402
from srtd_torchrl.config_checks import COLLECT_SETTINGS, TRAIN_SETTINGS, check_settings  # noqa: E402
from srtd_torchrl.data.named_mixes import named_mix  # noqa: E402
from srtd_torchrl.errors import SrtdError  # noqa: E402
from srtd_torchrl.evaluation.summarize import find_results, one_store, summary_cells  # noqa: E402
from srtd_torchrl.train import updates_for  # noqa: E402
from srtd_torchrl.trainers.run_identity import config_differences  # noqa: E402

HERE = Path(__file__).resolve().parent
PAPER = json.loads((HERE / "paper_table1.json").read_text())
PAPER_COLUMN = {"td3bc": "TD3+BC", "pcgrad": "PCGrad", "softmod": "SoftMod", "softmod_td3bc": "SoftMod",
                "srtd": "SRTD", "srtd_id": "SRTD+ID"}
DEFAULT_METHODS = ["td3bc", "pcgrad", "softmod_td3bc", "srtd", "srtd_id"]
DEFAULT_MIXES = ["mr10", "rp10", "me10", "mr5_rp3_me2"]


def run(command: list[str]) -> None:
    print("+", " ".join(command), flush=True)
    # its own process group, so that stopping this script also stops the launcher's worker processes
    process = subprocess.Popen(command, start_new_session=True)
    try:
        code = process.wait()
    except BaseException:  # Ctrl-C or SIGTERM (see main): stop the whole group, then stop here
        os.killpg(process.pid, signal.SIGTERM)
        process.wait()
        raise
    if code:
        raise subprocess.CalledProcessError(code, command)


def collect_overrides(args: argparse.Namespace) -> list[str]:
    return [f"behavior={args.behavior}", f"scale={args.scale}", f"data_root={args.data_root}",
            f"seed={args.data_seed}", *args.collect_overrides]


def train_job_overrides(args: argparse.Namespace) -> list[str]:
    """What every training job shares: scale, data root, logger and the shrunk budget."""
    overrides = [f"scale={args.scale}", f"data_root={args.data_root}", "logger=csv"]
    if args.updates:
        overrides += [f"scale.train.updates.default={args.updates}", f"++scale.train.updates.cql={args.updates}"]
    if args.embedding_epochs:
        overrides.append(f"scale.embedding.epochs={args.embedding_epochs}")
    return overrides


def preflight(args: argparse.Namespace) -> None:
    """Compose and check the collection's config and every training job's, before hours of work.

    A method or mix name that does not exist, an override Hydra cannot apply, or a value of the
    wrong type or range fails here, as ``srtd-collect`` or that job of ``srtd-train`` would fail.
    """
    if not args.skip_collect:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            check_settings(compose("collect", overrides=collect_overrides(args)), COLLECT_SETTINGS,
                           root="conf/collect.yaml")
    for method in args.methods:
        for mix in args.mixes:  # seeds change only `seed`: the lowest stands for them
            check_settings(job_config(args, method, mix, min(args.seeds)), TRAIN_SETTINGS, root="conf/train.yaml")


def job_config(args: argparse.Namespace, method: str, mix: str, seed: int) -> DictConfig:
    """The config ``srtd-train`` composes for this command's job of (method, mix, seed)."""
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        return compose("train", overrides=[f"method={method}", f"dataset={mix}", f"seed={seed}",
                                           *train_job_overrides(args), *args.train_overrides])


def this_commands_run(result: dict, args: argparse.Namespace) -> bool:
    """Whether this command would have trained ``result``'s run: the same settings (read in today's keys) and
    the budget its config gives."""
    cfg = job_config(args, result["method"], result["mix"]["name"], result["seed"])
    return result.get("updates") == updates_for(cfg) and not config_differences(result.get("config", {}), cfg)


def collect(args: argparse.Namespace) -> None:
    run([sys.executable, "-m", "data_collection.collect", *collect_overrides(args)])


def train(args: argparse.Namespace) -> Path:
    sweep = args.out / "sweep"
    overrides = [f"method={','.join(args.methods)}", f"dataset={','.join(args.mixes)}",
                 f"seed={','.join(map(str, args.seeds))}", *train_job_overrides(args), f"hydra.sweep.dir={sweep}"]
    if args.launcher != "basic":
        overrides.append(f"hydra/launcher={args.launcher}")
    if args.launcher == "local_parallel":
        overrides.append(f"hydra.launcher.n_jobs={args.jobs}")
    # each job's threads=auto divides the cores by hydra.launcher.n_jobs (srtd_torchrl/threads.py)
    run([sys.executable, "-m", "srtd_torchrl.train", "-m", *overrides, *args.train_overrides])
    return sweep


def table(sweep: Path, args: argparse.Namespace, wall_s: float) -> dict:
    """Measured cells beside the paper's, in the paper's row and column order."""
    asked = {path: r for path, r in find_results(sweep).items() if r["method"] in args.methods
             and r["mix"]["name"] in args.mixes and r["seed"] in args.seeds}
    counted = {path: r for path, r in asked.items() if this_commands_run(r, args)}  # the folder keeps other jobs
    sources = sorted({source for mix in args.mixes  # one store per row: SrtdError names a run on another
                      for source in one_store({p: r for p, r in counted.items() if r["mix"]["name"] == mix})})
    results = list(counted.values())
    groups: dict[tuple[str, str], list[dict]] = {}
    for result in results:  # by method name: --train-overrides may change the method's label
        groups.setdefault((result["mix"]["name"], result["method"]), []).append(result)
    _, _, by_name = summary_cells(groups)
    rows = []
    for mix in args.mixes:
        row = {"mix": mix, "label": named_mix(mix).label, "cells": {}}
        for method in args.methods:
            measured = by_name.get((mix, method))
            column = PAPER_COLUMN.get(method)
            paper = PAPER["rows"].get(mix, [])[PAPER["methods"].index(column)] if column else None
            row["cells"][method] = {"measured": measured, "paper": paper}
        rows.append(row)
    return {"rows": rows, "methods": args.methods, "scale": args.scale, "behavior_sources": sources,
            "updates": args.updates, "embedding_epochs": args.embedding_epochs, "seeds": args.seeds,
            "wall_time_s": wall_s, "run_time_s": sum(r["train_wall_time_s"] for r in results),
            "runs": len(results), "left_out": len(asked) - len(results),
            "date": datetime.date.today().isoformat(),
            "paper_source": PAPER["source"]}


def markdown(report: dict) -> str:
    budget = f"{report['updates'] or 'scale default'} updates"
    if report["embedding_epochs"]:
        budget += f", {report['embedding_epochs']} embedding epochs"
    lines = [f"MT10 success rate (%) at the last step, mean ± 95% CI over seeds {report['seeds']}; "
             f"{' and '.join(report['behavior_sources']) or 'no'} data at scale={report['scale']}, {budget}; "
             f"{report['runs']} runs ({report['run_time_s'] / 60:.0f} min of agent training summed over runs), "
             f"{report['wall_time_s'] / 60:.0f} min wall time for this command, {report['date']}. "
             "Each cell: measured (paper)." + (f" Left out: {report['left_out']} runs of these methods, mixes and "
                                               "seeds trained under other settings, another budget or other data."
                                               if report.get("left_out") else ""), "",
             "| MR RP ME | " + " | ".join(report["methods"]) + " |", "|---" * (len(report["methods"]) + 1) + "|"]
    for row in report["rows"]:
        cells = []
        for method in report["methods"]:
            cell = row["cells"][method]
            measured = cell["measured"]
            text = f"{measured['mean']:.2f} ± {measured['ci95']:.2f}" if measured else "not run"
            if measured and measured["n"] != len(report["seeds"]):
                text += f" (n={measured['n']})"
            paper = cell["paper"]
            cells.append(f"{text} ({paper[0]:.2f} ± {paper[1]:.2f})" if paper else text)
        lines.append(f"| {row['label']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def bar_chart(report: dict, path: Path) -> None:
    methods, rows = report["methods"], report["rows"]
    width = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.8 * len(rows) + 2), 4.5))
    for j, method in enumerate(methods):
        xs = [i + (j - (len(methods) - 1) / 2) * width for i in range(len(rows))]
        measured = [r["cells"][method]["measured"] for r in rows]
        ax.bar(xs, [m["mean"] if m else 0 for m in measured], width, yerr=[m["ci95"] if m else 0 for m in measured],
               label=method, capsize=2)
        paper = [r["cells"][method]["paper"] for r in rows]
        ax.scatter(xs, [p[0] if p else float("nan") for p in paper], marker="_", s=200, color="black",
                   label="paper" if j == 0 else None, zorder=3)
    ax.set_xticks(range(len(rows)), [r["label"] for r in rows])
    ax.set_ylabel("MT10 success rate (%)")
    ax.set_ylim(bottom=0)  # a rate is never negative; a 3-seed CI can reach below 0
    ax.set_title(f"Table 1, CPU-sized ({' and '.join(report['behavior_sources']) or 'no'} data, "
                 f"scale={report['scale']})\n"
                 "bars: measured, 95% CI over seeds; ticks: paper", fontsize=9)
    ax.legend(fontsize=7, ncol=min(len(methods) + 1, 6), loc="upper center", bbox_to_anchor=(0.5, -0.1),
              frameon=False)  # below the axes, where it hides no bar or tick
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="folder of the sweep and the table")
    parser.add_argument("--data-root", type=Path, default=None, help="dataset store (default: OUT/data)")
    parser.add_argument("--behavior", choices=["scripted", "sac"], default="scripted")
    parser.add_argument("--scale", default="small")
    parser.add_argument("--data-seed", type=int, default=0)
    parser.add_argument("--methods", nargs="+", default=DEFAULT_METHODS)
    parser.add_argument("--mixes", nargs="+", default=DEFAULT_MIXES)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--updates", type=int, default=3000, help="agent updates per run (0: the scale's)")
    parser.add_argument("--embedding-epochs", type=int, default=3, help="SRTD pre-training epochs (0: the scale's)")
    parser.add_argument("--launcher", choices=["basic", "local_parallel", "slurm"], default="local_parallel")
    parser.add_argument("--jobs", type=int, default=2, help="parallel jobs with --launcher local_parallel")
    parser.add_argument("--collect-overrides", nargs="*", default=[], help="extra srtd-collect overrides")
    parser.add_argument("--train-overrides", nargs="*", default=[], help="extra srtd-train overrides")
    parser.add_argument("--skip-collect", action="store_true", help="the datasets are already in --data-root")
    parser.add_argument("--skip-train", action="store_true", help="only tabulate the runs already in OUT/sweep")
    parser.add_argument("--results-dir", type=Path, default=HERE / "results", help="where the dated copies go")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))  # unwinds through run()
    args.out = args.out.resolve()
    args.data_root = (args.data_root or args.out / "data").resolve()
    if not args.skip_train:
        try:
            preflight(args)
        except (SrtdError, HydraException) as err:  # as the commands report bad input: one message, status 2
            print(f"reproduce_table1: error: {err}", file=sys.stderr)
            sys.exit(2)
    args.out.mkdir(parents=True, exist_ok=True)
    began = time.perf_counter()
    if not args.skip_collect:
        collect(args)
    sweep = args.out / "sweep" if args.skip_train else train(args)
    try:
        report = table(sweep, args, time.perf_counter() - began)
    except SrtdError as err:  # runs of one mix on two stores
        print(f"reproduce_table1: error: {err}", file=sys.stderr)
        sys.exit(2)
    text = markdown(report)
    print("\n" + text)
    write_text_atomic(args.out / "table1.md", text)
    write_text_atomic(args.out / "table1.json", json.dumps(report, indent=2))
    bar_chart(report, args.out / "table1.png")
    results = args.results_dir
    results.mkdir(parents=True, exist_ok=True)
    for name in ("table1.md", "table1.json", "table1.png"):
        stem, suffix = name.split(".")
        shutil.copyfile(args.out / name, results / f"{stem}-{report['date']}.{suffix}")
    print(f"wrote {args.out / 'table1.md'}, table1.json, table1.png (copies in {results})")


if __name__ == "__main__":
    main()
