"""``srtd-train``: train one offline agent on a dataset mix, evaluate it, write ``results.json``.

Reads top to bottom: the mix from the store, the task conditioning, the replay buffer, the
method (``conf/method``: networks, TorchRL loss, update rule), the logger, the evaluator, then
the resumable training loop and a final evaluation.

Examples::

    srtd-train dataset=mr5_rp3_me2 method=td3bc scale=small data_root=data
    srtd-train -m method=td3bc,cql seed=0,1,2        # then: srtd-summarize multirun/train/<date>
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.errors import InstantiationException
from omegaconf import DictConfig, OmegaConf
from torchrl.data import TensorDictReplayBuffer
from torchrl.record.loggers import get_logger

from srtd_torchrl.atomic import write_json_atomic
from srtd_torchrl.conditioning import EMBEDDING_CONDITIONINGS, Conditioning, make_conditioning
from srtd_torchrl.config import HYDRA_CONFIG_PATH
from srtd_torchrl.config_checks import TRAIN_SETTINGS, check_settings
from srtd_torchrl.data import DatasetStore, MixData, load_mix
from srtd_torchrl.data.buffer import memmap_buffer
from srtd_torchrl.data.mix_data import configurations_of
from srtd_torchrl.data.named_mixes import composed_mix
from srtd_torchrl.data.task_rewards import TASK_REWARDS_KEY, task_rewards
from srtd_torchrl.device import check_network_precision, resolve_device, set_flush_denormal, set_matmul_precision
from srtd_torchrl.embedding import EmbeddingConditioning
from srtd_torchrl.embedding.diagnostics import embedding_diagnostics
from srtd_torchrl.embedding.imaginary import imaginary_demonstrations, with_imagined
from srtd_torchrl.embedding.imagination_quality import (
    ImaginationQuality,
    imagination_quality,
    warn_of_poor_imagination,
)
from srtd_torchrl.embedding.online_diagnostics import RecordingContext, online_embedding_report
from srtd_torchrl.embedding.stage import run_embedding_stage
from srtd_torchrl.envs import available_suites
from srtd_torchrl.envs.suites import env_settings
from srtd_torchrl.errors import MixError, SrtdError, exit_on_bad_input
from srtd_torchrl.evaluation import SuiteEvaluator
from srtd_torchrl.folder_lock import FolderLock
from srtd_torchrl.methods import OfflineMethod
from srtd_torchrl.modules import TASK_CONTEXT, ObservationNormalizer, make_normalizer
from srtd_torchrl.threads import set_threads
from srtd_torchrl.trainers import OfflineTrainer
from srtd_torchrl.trainers.run_identity import claim_run
from srtd_torchrl.versions import package_versions

RESULTS = "results.json"
ONE_HOT_LED = ("one_hot", "one_hot_embedding")  # conditionings whose context starts with the one-hot id
PIPELINE_KEYS = ("name", "conditioning", "n", "embedding", "quality", "imaginary", "hca", "relabel")


@dataclass
class TrainingSetup:
    """Everything a run is built from, before the first update."""

    mix: MixData
    conditioning: Conditioning
    buffer: TensorDictReplayBuffer
    method: OfflineMethod
    evaluator: SuiteEvaluator
    updates: int
    device: torch.device
    threads: int
    zero_shot: SuiteEvaluator | None = None
    imagined: int = 0
    imagination: ImaginationQuality | None = None
    embedding_diagnostics: dict[str, Any] | None = None
    embedding_stage: dict[str, Any] | None = None


def updates_for(cfg: DictConfig) -> int:
    """The scale's update budget for the chosen method (``scale.train.updates``)."""
    budget = cfg.scale.train.updates
    return int(budget.get(cfg.method.name, budget.default))


def build_method(cfg: DictConfig, *, observation_dim: int, context_dim: int, action_dim: int,
                 normalizer: ObservationNormalizer | None) -> OfflineMethod:
    """Instantiate ``conf/method`` (its ``_target_``, with its ``loss`` as a partial)."""
    spec = OmegaConf.to_container(cfg.method, resolve=True)
    for key in PIPELINE_KEYS:  # read by the pipeline, not by the agent
        spec.pop(key, None)
    try:
        return hydra.utils.instantiate(spec, observation_dim=observation_dim, context_dim=context_dim,
                                       action_dim=action_dim, normalizer=normalizer, _convert_="all")
    except InstantiationException as err:
        if isinstance(err.__cause__, ValueError):  # a setting the method or its loss refused
            raise SrtdError(f"conf/method/{cfg.method.name}.yaml", "method", str(err.__cause__)) from None
        raise


def check_conditioning(cfg: DictConfig) -> None:
    """The method's conditioning fits its stages and the normalization asked for."""
    where, conditioning = f"conf/method/{cfg.method.name}.yaml", cfg.method.conditioning
    if conditioning in EMBEDDING_CONDITIONINGS and "embedding" not in cfg.method:
        raise SrtdError(where, "conditioning", f"got {conditioning!r}, which needs an embedding stage this method "
                        "lacks; expected 'one_hot' (or use te, srtd, srtd_id, srtd_hca)")
    if cfg.method.get("relabel") and conditioning != "one_hot":
        raise SrtdError(where, "conditioning", f"got {conditioning!r}, expected 'one_hot' (relabelled transitions "
                        "take the one-hot context of their new task)")
    if cfg.method.get("imaginary") and conditioning != "embedding":
        raise SrtdError(where, "conditioning", f"got {conditioning!r}, expected 'embedding' (imaginary "
                        "demonstrations carry the z they were imagined from as their context)")
    if cfg.scale.train.normalize_observations == "per_task" and conditioning not in ONE_HOT_LED:
        raise SrtdError(f"conf/scale/{cfg.scale.name}.yaml", "train.normalize_observations",
                        f"'per_task' picks each task's statistics by the one-hot id, which conditioning "
                        f"{conditioning!r} does not give the agent; expected 'none' or 'global', or a conditioning "
                        f"in {ONE_HOT_LED}")


def prepare(cfg: DictConfig, run_dir: Path, *, progress: bool = True) -> TrainingSetup:
    """Load and check everything (and run an embedding method's embedding stage) before the agent."""
    check_settings(cfg, TRAIN_SETTINGS, root="conf/train.yaml")
    threads = set_threads(cfg.threads)
    set_flush_denormal(bool(cfg.flush_denormal))  # threads inherit it only if set before they start: first thing
    device = resolve_device(str(cfg.device))
    set_matmul_precision(str(cfg.matmul_precision), device=device)
    check_network_precision(str(cfg.method.get("precision", "fp32")), device=device,
                            where=f"conf/method/{cfg.method.name}.yaml")
    torch.manual_seed(int(cfg.seed))
    spec = composed_mix(cfg.dataset)
    gamma = cfg.method.quality.gamma if "quality" in cfg.method else 0.99
    mix = load_mix(DatasetStore(cfg.data_root), spec, suite=cfg.env.name, gamma=gamma)
    first = mix.datasets[0]
    if first.metadata.max_episode_steps != cfg.env.max_episode_steps:
        raise SrtdError(first.path / "dataset.json", "max_episode_steps",
                        f"{first.metadata.max_episode_steps}, but env.max_episode_steps is "
                        f"{cfg.env.max_episode_steps} (use the scale the data was collected at)")
    if "configurations" in cfg.env and configurations_of(first.metadata) != cfg.env.configurations:
        raise SrtdError(first.path / "dataset.json", "extra.configurations",
                        f"{configurations_of(first.metadata)!r}, but env.configurations is "
                        f"{cfg.env.configurations!r} (evaluate on the configurations the data was collected on)")
    if cfg.zero_shot is not None and cfg.zero_shot not in available_suites():  # before the embedding stage
        raise SrtdError("conf/train.yaml", "zero_shot",
                        f"got {cfg.zero_shot!r}, expected null or one of {list(available_suites())}")
    if cfg.zero_shot and cfg.method.conditioning != "embedding":
        raise SrtdError("conf/train.yaml", "zero_shot", f"{cfg.method.name} conditions on {cfg.method.conditioning}, "
                        "which needs task ids that unseen tasks do not have; use conditioning 'embedding' (te, srtd, "
                        "srtd_id, srtd_hca)")
    check_conditioning(cfg)
    batch_size = int(cfg.scale.train.batch_size)
    if batch_size > mix.data.batch_size[0]:
        raise MixError(spec.source, "batch_size", f"got {batch_size}, expected 1..{mix.data.batch_size[0]} "
                       "(the number of transitions in the mix)")
    claim_run(cfg, run_dir, updates=updates_for(cfg))  # the last check: every stage after it writes into run_dir
    embedding, stage, diagnostics = None, None, None
    if cfg.method.conditioning in EMBEDDING_CONDITIONINGS:
        stage = run_embedding_stage(cfg, mix, run_dir / "embedding", progress=progress, device=device)
        embedding = stage.conditioning
    conditioning = make_conditioning(cfg.method.conditioning, num_tasks=mix.suite.num_tasks, embedding=embedding,
                                     data=mix.data)
    conditioning.annotate(mix.data)
    if embedding is not None:  # what z carries, before the agent relies on it
        z = mix.data.get(TASK_CONTEXT) if conditioning is embedding else embedding.contexts(mix.data)[0]
        diagnostics = embedding_diagnostics(mix.data, z=z, seed=int(cfg.seed))
    if cfg.method.get("relabel"):
        mix.data.set(TASK_REWARDS_KEY, task_rewards(mix, benchmark_seed=int(cfg.env.benchmark_seed),
                                                    configurations=str(cfg.env.get("configurations", "mt1")),
                                                    progress=progress))
    data, imagined, imagination = mix.data, None, None
    if cfg.method.get("imaginary"):
        imagined = imaginary_demonstrations(data, embedding.learner, seed=int(cfg.seed), **cfg.method.imaginary)
        imagination = imagination_quality(data, embedding.learner, seed=int(cfg.seed))
        warn_of_poor_imagination(imagination, embedding_epochs=int(cfg.scale.embedding.epochs),
                                 sr_weight=float(cfg.method.embedding.sr_weight))
        data = with_imagined(data, imagined)
    buffer = memmap_buffer(data, batch_size=batch_size, seed=int(cfg.seed))
    normalizer = make_normalizer(str(cfg.scale.train.normalize_observations), observation=mix.data["observation"],
                                 task_id=mix.data["task_id"], num_tasks=mix.suite.num_tasks)
    method = build_method(cfg, observation_dim=mix.observation_dim, context_dim=conditioning.dim,
                          action_dim=mix.action_dim, normalizer=normalizer).to(device)
    env_kwargs = env_settings(cfg.env)
    evaluator = SuiteEvaluator(mix.suite, tasks=list(mix.assignment), env_kwargs=env_kwargs, seed=int(cfg.seed),
                               episodes_per_task=int(cfg.scale.train.eval_episodes), progress=progress)
    zero_shot = None
    if cfg.zero_shot:
        zero_shot = SuiteEvaluator(cfg.zero_shot, env_kwargs=env_kwargs, seed=int(cfg.seed),
                                   episodes_per_task=int(cfg.scale.train.eval_episodes), progress=progress)
    return TrainingSetup(mix, conditioning, buffer, method, evaluator, updates_for(cfg), device, threads, zero_shot,
                         0 if imagined is None else imagined.batch_size[0], imagination, diagnostics,
                         None if stage is None else stage.summary)


def method_label(cfg: DictConfig, overrides: list[str]) -> str:
    """The method's name plus its command-line ``method.*`` overrides, e.g. ``srtd[n=8]``.

    ``srtd-summarize`` groups runs by this label, so a sweep over ``method.n`` gives one column per ``n``.
    """
    changed = sorted(o.split("method.", 1)[1] for o in overrides if o.lstrip("+~").startswith("method."))
    return f"{cfg.method.name}[{','.join(changed)}]" if changed else str(cfg.method.name)


def headline(final, mix: MixData) -> dict[str, Any]:
    """The number a table reports: MT10's success rate at the last step, or, on the drone suite, the
    normalized return (return / the task's best online return recorded at collection; main Table 2).
    A task whose best online return is not positive cannot be normalized; it is listed, not averaged."""
    if mix.suite.name.startswith("drone"):
        best = {d.metadata.task: d.metadata.extra.get("best_online_return") for d in mix.datasets}
        missing = [task for task, value in best.items() if value is None]
        if missing:
            raise SrtdError(mix.datasets[0].path / "dataset.json", "extra.best_online_return",
                            f"missing for {missing}: normalized returns need it (collect with srtd-collect)")
        per_task = {t.task: 100.0 * t.mean_return / best[t.task] for t in final.tasks if best[t.task] > 0}
        skipped = sorted(task for task, value in best.items() if value <= 0)  # nothing to normalize by
        value = sum(per_task.values()) / len(per_task) if per_task else float("nan")
        return {"metric": "normalized_return", "value": value, "per_task": per_task, "not_normalized": skipped}
    per_task = {t.task: 100.0 * t.success_last for t in final.tasks}
    return {"metric": "success_last", "value": 100.0 * final.mean_success_last, "per_task": per_task}


def run_training(cfg: DictConfig, run_dir: Path, *, progress: bool = True, label: str | None = None
                 ) -> dict[str, Any]:
    """Train, evaluate and write ``run_dir/results.json``; resumes from ``run_dir``'s checkpoint.

    ``label`` names the method in summaries (default: ``cfg.method.name``).
    """
    with FolderLock(run_dir, busy="another srtd-train is writing this run folder; wait for it, or train into "
                    "a new folder (hydra.run.dir=...)"):
        return _train_and_evaluate(cfg, run_dir, progress=progress, label=label)


def _train_and_evaluate(cfg: DictConfig, run_dir: Path, *, progress: bool, label: str | None) -> dict[str, Any]:
    setup = prepare(cfg, run_dir, progress=progress)
    logger = None
    if cfg.logger.backend:
        extra = {"project": cfg.logger.project, "mode": cfg.logger.mode} if cfg.logger.backend == "wandb" else {}
        logger = get_logger(cfg.logger.backend, logger_name=str(run_dir), experiment_name="logs", **extra)

    def evaluate(method: OfflineMethod):
        return setup.evaluator.evaluate(method.policy, setup.conditioning.online())

    train = cfg.scale.train
    trainer = OfflineTrainer(method=setup.method, buffer=setup.buffer, total_updates=setup.updates, run_dir=run_dir,
                             logger=logger, evaluate=evaluate, eval_every=int(train.eval_every),
                             checkpoint_every=int(train.checkpoint_every), log_every=int(train.log_every),
                             progress=progress, device=setup.device)
    began = time.perf_counter()
    outcome = trainer.train()
    context = setup.conditioning.online()
    recorder = RecordingContext(context) if isinstance(setup.conditioning, EmbeddingConditioning) else None
    final = setup.evaluator.evaluate(setup.method.policy, recorder or context)
    online_embedding = None
    if recorder is not None:  # where the agent's own z lands, against its task's training z
        online_embedding = online_embedding_report(recorder, train_z=setup.mix.data.get(TASK_CONTEXT),
                                                   train_task=setup.mix.data.get("task_id"),
                                                   names=list(setup.mix.suite.tasks))
    results = {
        "method": cfg.method.name,
        "method_label": label or str(cfg.method.name),
        "mix": {"name": setup.mix.spec.name, "label": setup.mix.spec.label, "rule": setup.mix.spec.rule,
                "assignment": setup.mix.assignment},
        "suite": setup.mix.suite.name,
        "seed": int(cfg.seed),
        "scale": cfg.scale.name,
        "threads": setup.threads,
        "behavior_sources": sorted({d.metadata.behavior_source for d in setup.mix.datasets}),
        **final.as_dict(),
        "headline": headline(final, setup.mix),
        "imagined_transitions": setup.imagined,
        "imagination_quality": None if setup.imagination is None else setup.imagination.as_dict(),
        "embedding_diagnostics": setup.embedding_diagnostics,
        "embedding_stage": setup.embedding_stage,
        "online_embedding": online_embedding,
        "updates": outcome.updates,
        "resumed_from": outcome.resumed_from,
        "train_wall_time_s": outcome.wall_time_s,  # the whole run's, over every session that trained it
        "wall_time_s": time.perf_counter() - began,  # this session's training and final evaluation
        "last_losses": outcome.last_losses,
        "evaluations": outcome.evaluations,
        "package_versions": package_versions(),
        "config": OmegaConf.to_container(cfg, resolve=True),
    }
    if setup.zero_shot is not None:
        zero_shot = setup.zero_shot.evaluate(setup.method.policy, setup.conditioning.online())
        results["zero_shot"] = {"suite": cfg.zero_shot, **zero_shot.as_dict()}
        print(f"\nzero-shot on {cfg.zero_shot}: {100 * zero_shot.mean_success_last:.1f}% success at the last step")
        setup.zero_shot.close()
    write_json_atomic(run_dir / RESULTS, results)
    print(f"\n{cfg.method.name} on {setup.mix.spec.name} ({setup.mix.spec.label}), seed {cfg.seed}, "
          f"{outcome.updates} updates\n{final.format_table()}")
    setup.evaluator.close()
    return results


@hydra.main(config_path=HYDRA_CONFIG_PATH, config_name="train", version_base="1.3")
@exit_on_bad_input("srtd-train")
def main(cfg: DictConfig) -> None:
    hydra_cfg = HydraConfig.get()
    run_training(cfg, Path(hydra_cfg.runtime.output_dir), label=method_label(cfg, list(hydra_cfg.overrides.task)))


if __name__ == "__main__":
    main()
