"""``srtd-run``: the whole pipeline for one configuration: collect (or reuse), train, evaluate.

Collects exactly the datasets the mix needs (skipping those already in the store), trains the
method on them and prints the per-task table. ``+experiment=quickstart`` is the README's
CPU-sized run; ``scale=paper behavior=sac`` is the paper's. It lives here, beside the
collection, because it joins both packages: the library (``srtd_torchrl``) never imports
Stable-Baselines3.

Examples::

    srtd-run +experiment=quickstart
    srtd-run dataset=me10 method=cql behavior=sac scale=paper data_root=/big/disk/data
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from data_collection.collect import BEHAVIORS, collect_task
from srtd_torchrl.config import HYDRA_CONFIG_PATH
from srtd_torchrl.config_checks import COLLECT_SETTINGS, TRAIN_SETTINGS, check_settings
from srtd_torchrl.data import DatasetStore
from srtd_torchrl.data.named_mixes import composed_mix
from srtd_torchrl.envs import get_suite
from srtd_torchrl.errors import SrtdError, exit_on_bad_input
from srtd_torchrl.evaluation.summarize import summarize
from srtd_torchrl.threads import set_threads
from srtd_torchrl.train import method_label, run_training


def collect_mix(cfg: DictConfig) -> DatasetStore:
    """Collect every dataset of ``cfg.dataset`` that the store lacks."""
    check_settings(cfg, COLLECT_SETTINGS + TRAIN_SETTINGS, root="conf/run.yaml")
    set_threads(cfg.threads)  # conf/train.yaml's key, composed into run.yaml
    if cfg.behavior not in BEHAVIORS:
        raise SrtdError("conf/run.yaml", "behavior", f"got {cfg.behavior!r}, expected one of {BEHAVIORS}")
    suite = get_suite(cfg.env.name)
    spec = composed_mix(cfg.dataset)
    store = DatasetStore(cfg.data_root)
    for task, quality in spec.assign(suite.tasks).items():
        collect_task(task, qualities=[quality], seed=int(cfg.collect_seed), suite=suite, store=store, cfg=cfg)
    return store


def run_pipeline(cfg: DictConfig, run_dir: Path, *, label: str | None = None) -> dict:
    """Collect, then train and evaluate, then summarize the run; returns the results written to ``run_dir``."""
    collect_mix(cfg)
    results = run_training(cfg, run_dir, label=label)
    summarize(run_dir)
    print(f"\nbehaviour source: {cfg.behavior}, scale: {cfg.scale.name}\n"
          f"data:    {Path(cfg.data_root).resolve()}  (srtd-data list {cfg.data_root})\n"
          f"run:     {run_dir.resolve()}  (results.json, run.json, checkpoint.pt, logs/)\n"
          f"summary: {(run_dir / 'summary.md').resolve()}  (srtd-summarize FOLDER tables every run below FOLDER)")
    if cfg.scale.name != "paper":
        print("the paper's scale: srtd-run behavior=sac scale=paper (days of CPU; see README, 'Paper tables')")
    return results


@hydra.main(config_path=HYDRA_CONFIG_PATH, config_name="run", version_base="1.3")
@exit_on_bad_input("srtd-run")
def main(cfg: DictConfig) -> None:
    hydra_cfg = HydraConfig.get()
    run_pipeline(cfg, Path(hydra_cfg.runtime.output_dir), label=method_label(cfg, list(hydra_cfg.overrides.task)))


if __name__ == "__main__":
    main()
