"""``srtd-embed-map RUN [RUN ...]``: t-SNE maps of the task embeddings of trained runs (appendix Figure 2).

For each run folder of an embedding method (``te``, ``srtd``, ...), the task encoder of its
finished embedding stage embeds a seeded sample of the run's training mix; t-SNE
(scikit-learn) maps ``z`` to 2-D, coloured by task. Each run gets ``embedding_map.png`` in
its folder; with ``--output`` all runs are also drawn side by side in one figure (pass a TE
run and an SRTD run to get Figure 2's comparison). ``--diagnostics`` also writes each run's
``embedding_diagnostics.json`` (:mod:`srtd_torchrl.embedding.diagnostics`: what ``z`` tells of
the task, measured on held-out transitions; ``srtd-train`` records the same in ``results.json``).
Where ``results.json`` holds the embedding stage's logged losses, each run also gets
``embedding_losses.png``: every loss over the stage's updates. The task encoder is rebuilt from
the stage's own ``embedding/stage.json`` (runs from before it existed: from ``results.json``'s config).

Example::

    srtd-embed-map outputs/train/te/mr10/seed0/<date> outputs/train/srtd/mr10/seed0/<date> --output te_vs_srtd.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from srtd_torchrl.atomic import write_json_atomic
from srtd_torchrl.conditioning import EMBEDDING_CONDITIONINGS
from srtd_torchrl.data import DatasetStore, MixData, MixSpec, load_mix
from srtd_torchrl.embedding import EmbeddingConditioning, EmbeddingLearner
from srtd_torchrl.embedding.diagnostics import embedding_diagnostics
from srtd_torchrl.errors import SrtdError, exit_on_bad_input
from srtd_torchrl.stages import STAGE_FILE, load_embedding_learner
from srtd_torchrl.threads import add_threads_argument, set_threads
from srtd_torchrl.trainers import load_checkpoint

MAP_FILE = "embedding_map.png"
DIAGNOSTICS_FILE = "embedding_diagnostics.json"
LOSSES_FILE = "embedding_losses.png"


def map_panel(mix: MixData, z: torch.Tensor, title: str, *, samples: int, seed: int
              ) -> tuple[np.ndarray, np.ndarray, list[str], str]:
    """``(z [S, latent], task_id [S], task names, title)`` for a seeded sample of an embedded mix."""
    pick = torch.randperm(len(z), generator=torch.Generator().manual_seed(seed))[:samples].sort().values
    return z[pick].numpy(), mix.data["task_id"][pick].numpy(), list(mix.suite.tasks), title


def embedded_mix(run_dir: Path, data_root: str | None) -> tuple[MixData, torch.Tensor, str, dict]:
    """The run's training mix, ``z`` of its every transition from the run's embedding stage, a title, and
    the run's ``results.json``."""
    results_file = run_dir / "results.json"
    if not results_file.is_file():
        raise SrtdError(results_file, None, "missing (is this a finished srtd-train run folder?)")
    results = json.loads(results_file.read_text())
    cfg = OmegaConf.create(results["config"])
    if cfg.method.conditioning not in EMBEDDING_CONDITIONINGS:
        raise SrtdError(results_file, "method", f"{cfg.method.name} has no task embeddings (one-hot method)")
    spec = MixSpec.from_config(cfg.dataset, source=str(results_file))
    mix = load_mix(DatasetStore(data_root or cfg.data_root), spec, suite=cfg.env.name)
    stage = run_dir / "embedding"
    if (stage / STAGE_FILE).is_file():
        learner = load_embedding_learner(stage)
    else:  # a run from before stage.json (and before method.stages): its config has the same arguments
        learner = EmbeddingLearner(observation_dim=mix.observation_dim, action_dim=mix.action_dim,
                                   n=int(cfg.method.n), **cfg.method.embedding)
        learner.load_state_dict(load_checkpoint(stage / "checkpoint.pt")["method"])
    z, _ = EmbeddingConditioning(learner).embed(mix.data)
    return mix, z, f"{cfg.method.name} on {spec.name} ({spec.label})", results


def draw_losses(history: list[dict[str, float]], output: Path, *, title: str) -> None:
    """Each logged loss of the embedding stage over its updates, one panel per loss, written to ``output``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [k for k in history[0] if k != "updates"]
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3.0), squeeze=False)
    steps = [row["updates"] for row in history]
    for axis, name in zip(axes[0], names, strict=True):
        axis.plot(steps, [row[name] for row in history])
        axis.set_title(name.removeprefix("loss_"), fontsize=9)
        axis.set_xlabel("update", fontsize=8)
        axis.tick_params(labelsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    tmp = output.with_name(f".{output.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(output)


def draw_maps(panels: list[tuple[np.ndarray, np.ndarray, list[str], str]], output: Path, *, seed: int) -> None:
    """One t-SNE scatter per panel, side by side, written to ``output``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.manifold import TSNE
    from threadpoolctl import threadpool_limits

    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 5.5), squeeze=False)
    for axis, (z, task_id, tasks, title) in zip(axes[0], panels, strict=True):
        tsne = TSNE(n_components=2, perplexity=min(30.0, len(z) - 1.0), random_state=seed, init="pca")
        # One OpenMP thread: scikit-learn's and PyTorch's OpenMP runtimes stalled a 200-point fit
        # for 43 s (against 1 s) when a PyTorch op ran between two fits in one process.
        with threadpool_limits(1, user_api="openmp"):
            points = tsne.fit_transform(z)
        colours = plt.get_cmap("tab10" if len(tasks) <= 10 else "tab20")
        for index in np.unique(task_id):
            rows = task_id == index
            axis.scatter(points[rows, 0], points[rows, 1], s=4, color=colours(index % colours.N), label=tasks[index])
        axis.set_title(title)
        axis.set_xticks([])
        axis.set_yticks([])
    axes[0][-1].legend(markerscale=3, fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    tmp = output.with_name(f".{output.name}.tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(output)


@exit_on_bad_input("srtd-embed-map")
def _main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="srtd-embed-map", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="srtd-train run folders of embedding methods")
    parser.add_argument("--output", type=Path, help="also draw all runs side by side here")
    parser.add_argument("--samples", type=int, default=2000, help="transitions per map (default 2000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data-root", help="the store, when it moved since training")
    parser.add_argument("--diagnostics", action="store_true",
                        help=f"also write {DIAGNOSTICS_FILE}: task probes from z, s and s ++ z, and the copycat check")
    add_threads_argument(parser)
    args = parser.parse_args(argv)
    set_threads(args.threads, where="srtd-embed-map", key="--threads")
    panels = []
    for run in args.runs:  # each run's mix embedded once, for its map and its diagnostics
        mix, z, title, results = embedded_mix(run, args.data_root)
        panels.append(map_panel(mix, z, title, samples=args.samples, seed=args.seed))
        history = (results.get("embedding_stage") or {}).get("loss_history")
        if history:
            draw_losses(history, run / LOSSES_FILE, title=f"embedding stage of {title}")
            print(f"wrote {run / LOSSES_FILE}")
        if args.diagnostics:
            report = embedding_diagnostics(mix.data, z=z, seed=args.seed)
            write_json_atomic(run / DIAGNOSTICS_FILE, report)
            probes = ", ".join(f"{k} {v:.2f}" for k, v in report["task_probe_accuracy"].items())
            print(f"{run}: task probe accuracy {probes} (chance {report['chance']:.2f}); copycat R^2 "
                  f"{report['copycat_r2']:.2f}; wrote {run / DIAGNOSTICS_FILE}")
    for run, panel in zip(args.runs, panels, strict=True):
        draw_maps([panel], run / MAP_FILE, seed=args.seed)
        print(f"wrote {run / MAP_FILE}")
    if args.output:
        draw_maps(panels, args.output, seed=args.seed)
        print(f"wrote {args.output}")


def main(argv: list[str] | None = None) -> None:
    _main(argv if argv is not None else sys.argv[1:])


if __name__ == "__main__":
    main()
