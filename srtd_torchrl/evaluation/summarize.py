"""``srtd-summarize FOLDER``: one table over every ``results.json`` of a sweep.

Rows are mixes, columns methods (with their ``method.*`` overrides, e.g. ``srtd[embedding.n=8]``); each
cell is the mean success (at the last step, as the paper's tables) over seeds with its 95%
Student-t interval, and the number of seeds. A second table gives the interquartile mean over
all (seed, task) scores with a 95% bootstrap interval.
Both are printed and written as ``summary.md`` and ``summary.csv`` in FOLDER.

A cell pools only runs that differ in their seed alone: runs of one method and mix whose
recorded config (less the seed, logging, threads and where the store lives), update count or
datasets differ get a column each, named by what differs, e.g. ``td3bc{updates=400}`` or
``td3bc{data=sac 1f0c9a2e}`` (a store recollected under the same mix). Run folders
without ``results.json`` (a failed or unfinished run) are listed under the tables.

Example:
    >>> rows = [{"method": "td3bc", "mix": {"name": "mr10", "label": "MR 10"}, "suite": "mt10", "seed": s,
    ...          "mean_success_last": v, "per_task": {"a": {"success_last": v}}} for s, v in enumerate([0.2, 0.3])]
    >>> print(summary_markdown(group_results(rows)).splitlines()[2])
    | mr10 (MR 10) | 25.00 ± 63.53 (n=2) |
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import math
import sys
from collections import defaultdict
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from srtd_torchrl.atomic import write_text_atomic
from srtd_torchrl.errors import SrtdError, exit_on_bad_input
from srtd_torchrl.evaluation.stats import bootstrap_iqm_ci, mean_ci95
from srtd_torchrl.trainers.run_identity import (
    NOT_IDENTITY,
    RUN_FILE,
    data_differences,
    flat_settings,
    method_in_stages,
)

RESULTS = "results.json"
Key = tuple[str, str]  # (mix cell label, method)
NOT_POOLED = (*NOT_IDENTITY, "seed")  # what may differ within a cell (the budget: the updates done stand for it)


def find_results(folder: Path) -> dict[Path, dict[str, Any]]:
    """Every ``results.json`` under ``folder``, by path; a malformed one is named, not skipped silently."""
    found = {}
    for path in sorted(folder.rglob(RESULTS)):
        try:
            result = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise SrtdError(path, None, f"not valid JSON ({err})") from None
        for key in ("method", "mix", "seed", "mean_success_last", "per_task"):
            if not isinstance(result, dict) or key not in result:
                raise SrtdError(path, key, "missing (not a srtd-train results file)")
        _check_shape(result, path)
        found[path] = result
    return found


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_shape(result: dict[str, Any], path: Path) -> None:
    """The types the tables read, each refused with its key (a hand-edited or foreign file)."""
    mix, per_task, headline = result["mix"], result["per_task"], result.get("headline")
    problems = [
        ("method", isinstance(result["method"], str), "a string"),
        ("mix", isinstance(mix, dict) and all(isinstance(mix.get(k), str) for k in ("name", "label")),
         "an object with the strings name and label"),
        ("seed", isinstance(result["seed"], int) and not isinstance(result["seed"], bool), "an integer"),
        ("mean_success_last", _number(result["mean_success_last"]), "a number"),
        ("per_task", isinstance(per_task, dict) and all(isinstance(t, dict) and _number(t.get("success_last"))
                                                        for t in per_task.values()),
         "an object of tasks, each with a number success_last"),
        ("headline", headline is None or (isinstance(headline, dict) and _number(headline.get("value"))
                                          and isinstance(headline.get("per_task"), dict)
                                          and all(_number(v) for v in headline["per_task"].values())),
         "an object with a number value and per_task numbers"),
        ("updates", _number(result.get("updates", 0)), "a number"),
        ("config", isinstance(result.get("config", {}), dict), "an object"),
    ]
    for key, holds, expected in problems:
        if not holds:
            raise SrtdError(path, key, f"expected {expected}, got {json.dumps(result.get(key))[:80]}")


def pooled_settings(result: dict[str, Any]) -> dict[str, Any]:
    """What must be equal for runs to share a cell: the recorded config less :data:`NOT_POOLED` (a method
    recorded before ``agent`` and ``stages`` in today's keys), the updates, and the datasets trained on
    (:func:`data_name`; absent for runs from before ``results.json`` recorded them)."""
    settings = flat_settings(method_in_stages(flat_settings(result.get("config", {}))), skip=NOT_POOLED)
    return (settings | ({"updates": result["updates"]} if "updates" in result else {})
            | ({"data": data_name(result["datasets"])} if "datasets" in result else {}))


def one_store(runs: dict[Path, dict[str, Any]]) -> list[str]:
    """The behaviour sources of ``runs``, the ``results.json`` (by path) that a table pools as one row.

    Raises :class:`~srtd_torchrl.errors.SrtdError` naming a run's file when it recorded other datasets than the
    first run (another store under the same mix, or one recollected) or other sources. Runs from before
    ``results.json`` recorded them count as ``unrecorded``.
    """
    for key in ("datasets", "behavior_sources"):
        recorded = [(path, run[key]) for path, run in runs.items() if key in run]
        other = next(((path, value) for path, value in recorded if value != recorded[0][1]), None)
        if other:
            (first, was), (path, now) = recorded[0], other
            what = data_differences(was, now) if key == "datasets" else [f"{was} against {now}"]
            raise SrtdError(path, key, f"trained on other data than {first} (" + "; ".join(what) + "); a table "
                            "pools runs of one store: train the stale runs again into another folder")
    return sorted({source for run in runs.values() for source in run.get("behavior_sources", ["unrecorded"])})


def data_name(datasets: list[dict[str, str]]) -> str:
    """A mix fingerprint (``results.json``'s ``datasets``) in a column label: its behaviour sources and the
    first 8 hex digits of a SHA-256 over its entries, so runs on two stores under one mix get two columns.

    Example:
        >>> data_name([{"task": "reach-v3", "quality": "RP", "behavior_source": "sac", "checksum": "sha256:ab"}])
        'sac 30dc3a07'
    """
    digest = hashlib.sha256(json.dumps(datasets, sort_keys=True).encode()).hexdigest()[:8]
    return f"{'+'.join(sorted({d['behavior_source'] for d in datasets}))} {digest}"


def group_results(results: Iterable[dict[str, Any]]) -> dict[Key, list[dict[str, Any]]]:
    """Runs by (mix, method label), the label extended by ``{key=value, ...}`` where runs of one label differ
    in more than their seed (:func:`pooled_settings`)."""
    by_label: dict[Key, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for result in results:
        mix = result["mix"]
        key = (f"{mix['name']} ({mix['label']})", result.get("method_label", result["method"]))
        by_label[key][json.dumps(pooled_settings(result), sort_keys=True, default=str)].append(result)
    groups: dict[Key, list[dict[str, Any]]] = {}
    for (mix, method), variants in by_label.items():
        if len(variants) == 1:
            groups[(mix, method)] = next(iter(variants.values()))
            continue
        settings = {name: json.loads(name) for name in variants}
        differing = sorted({k for s in settings.values() for k in s
                            if len({json.dumps(other.get(k), default=str) for other in settings.values()}) > 1})
        for name, runs in variants.items():
            named = ", ".join(f"{k}={settings[name].get(k)}" for k in differing)
            groups[(mix, f"{method}{{{named}}}")] = runs
    return groups


def runs_without_results(folder: Path) -> list[Path]:
    """Run folders under ``folder`` (a ``.hydra/`` or a ``run.json``) that hold no ``results.json``."""
    marks = {p.parent for p in folder.rglob(".hydra") if p.is_dir()} | {p.parent for p in folder.rglob(RUN_FILE)}
    return sorted(run for run in marks if not (run / RESULTS).exists() and run != folder)


def summary_cells(groups: dict[Key, list[dict[str, Any]]], *, score: Callable[[dict[str, Any]], float] | None = None
                  ) -> tuple[list[str], list[str], dict[Key, dict[str, float]]]:
    """Each cell's mean ± CI of ``score`` (default: the headline number) and the headline's IQM ± bootstrap CI
    (no interval from a single run: NaN)."""
    mixes = sorted({mix for mix, _ in groups})
    methods = sorted({method for _, method in groups})
    cells = {}
    for key, runs in groups.items():
        mean, half = mean_ci95([(score or _headline)(r) for r in runs])
        scores = np.array([_headline_per_task(r) for r in runs])
        value, low, high = bootstrap_iqm_ci(scores)
        if len(runs) < 2:  # resampling one run gives it back every time: an interval of zero width says nothing
            low = high = math.nan
        cells[key] = {"mean": mean, "ci95": half, "n": len(runs), "iqm": value, "iqm_low": low, "iqm_high": high}
    return mixes, methods, cells


def _headline(result: dict[str, Any]) -> float:
    """The run's reported number in percent: success at the last step, or the drone's normalized return."""
    if "headline" in result:
        return float(result["headline"]["value"])
    return 100.0 * result["mean_success_last"]


def _headline_per_task(result: dict[str, Any]) -> list[float]:
    if "headline" in result:
        return [float(v) for v in result["headline"]["per_task"].values()]
    return [100.0 * t["success_last"] for t in result["per_task"].values()]


def _metric_names(results: list[dict[str, Any]]) -> str:
    names = sorted({r.get("headline", {}).get("metric", "success_last") for r in results})
    return " / ".join({"success_last": "success rate (%) at the last step",
                       "normalized_return": "normalized return (%)"}.get(n, n) for n in names)


def summary_markdown(groups: dict[Key, list[dict[str, Any]]], *,
                     score: Callable[[dict[str, Any]], float] | None = None) -> str:
    """The mean ± 95% CI table (Markdown) of ``score`` (default: the headline number)."""
    mixes, methods, cells = summary_cells(groups, score=score)
    lines = ["| mix | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
    for mix in mixes:
        row = []
        for method in methods:
            cell = cells.get((mix, method))
            if cell is None:
                row.append("")
            else:
                ci = "n/a" if math.isnan(cell["ci95"]) else f"{cell['ci95']:.2f}"
                row.append(f"{cell['mean']:.2f} ± {ci} (n={cell['n']})")
        lines.append(f"| {mix} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def iqm_markdown(groups: dict[Key, list[dict[str, Any]]]) -> str:
    """The IQM [95% bootstrap CI] table (Markdown)."""
    mixes, methods, cells = summary_cells(groups)
    lines = ["| mix | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
    for mix in mixes:
        row = [("" if (c := cells.get((mix, m))) is None else f"{c['iqm']:.2f} [n/a: one run]"
                if math.isnan(c["iqm_low"]) else f"{c['iqm']:.2f} [{c['iqm_low']:.2f}, {c['iqm_high']:.2f}]")
               for m in methods]
        lines.append(f"| {mix} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def summary_csv(groups: dict[Key, list[dict[str, Any]]]) -> str:
    _, _, cells = summary_cells(groups)
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(["mix", "method", "n", "mean_success", "ci95", "iqm", "iqm_low", "iqm_high"])
    for (mix, method), c in sorted(cells.items()):
        writer.writerow([mix, method, c["n"], f"{c['mean']:.4f}", f"{c['ci95']:.4f}", f"{c['iqm']:.4f}",
                         f"{c['iqm_low']:.4f}", f"{c['iqm_high']:.4f}"])
    return out.getvalue()


def summarize(folder: Path) -> str:
    """Write ``summary.md`` and ``summary.csv`` in ``folder`` and return the Markdown."""
    if not folder.is_dir():
        raise SrtdError(folder, None, "no such folder (expected a Hydra multirun folder)")
    results = list(find_results(folder).values())
    if not results:
        raise SrtdError(folder, RESULTS, "none found under this folder")
    groups = group_results(results)
    text = (f"{_metric_names(results).capitalize()}, mean ± 95% CI over seeds ({len(results)} runs)\n\n"
            f"{summary_markdown(groups)}\n\nIQM over (seed, task) [95% bootstrap CI]\n\n{iqm_markdown(groups)}\n")
    if all(r.get("headline", {}).get("metric", "success_last") == "success_last" and _number(r.get("mean_success_any"))
           for r in results):  # Meta-World runs: its own definition beside the paper's
        text += ("\nSuccess rate (%) at any step (Meta-World's definition), mean ± 95% CI over seeds\n\n"
                 f"{summary_markdown(groups, score=lambda r: 100.0 * r['mean_success_any'])}\n")
    missing = runs_without_results(folder)
    if missing:
        text += (f"\n{len(missing)} run folder(s) without {RESULTS} (failed or unfinished; not in the tables):\n"
                 + "".join(f"- {run.relative_to(folder)}\n" for run in missing))
    write_text_atomic(folder / "summary.md", text)
    write_text_atomic(folder / "summary.csv", summary_csv(groups))
    return text


@exit_on_bad_input("srtd-summarize")
def _main(argv: list[str] | None) -> None:
    parser = argparse.ArgumentParser(prog="srtd-summarize", description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path, help="a multirun folder (or any folder of results.json files)")
    print(summarize(parser.parse_args(argv).folder))


def main(argv: list[str] | None = None) -> None:
    _main(argv if argv is not None else sys.argv[1:])


if __name__ == "__main__":
    main()
