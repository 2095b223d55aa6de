"""``srtd-train``: train one offline agent on a dataset mix, evaluate it, write ``results.json``.

Reads top to bottom, like TorchRL's sota scripts: check the settings, load the mix, run the
method's stages (``conf/method/<name>.yaml``'s ``stages``: the embedding pre-training, CDS's task
rewards, SRTD+ID's imagined transitions), write the task conditioning into the data, build the
replay buffer, the agent (``method.agent``: networks, TorchRL loss, update rule) and the
evaluator, then the resumable training loop and a final evaluation.

Examples::

    srtd-train dataset=mr5_rp3_me2 method=td3bc scale=small data_root=data
    srtd-train -m method=td3bc,cql seed=0,1,2        # then: srtd-summarize multirun/train/<date>
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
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
from srtd_torchrl.conditioning import (
    EMBEDDING_CONDITIONINGS,
    LABEL_FREE_CONDITIONINGS,
    STEERED_CONDITIONINGS,
    Conditioning,
    EpisodeMeanConditioning,
    NearestEliteContext,
    make_conditioning,
)
from srtd_torchrl.config import HYDRA_CONFIG_PATH
from srtd_torchrl.config_checks import TRAIN_SETTINGS, check_settings
from srtd_torchrl.data import DatasetStore, MixData, load_mix
from srtd_torchrl.data.buffer import memmap_buffer
from srtd_torchrl.data.mix_data import configurations_of
from srtd_torchrl.data.named_mixes import composed_mix
from srtd_torchrl.device import check_network_precision, resolve_device, set_flush_denormal, set_matmul_precision
from srtd_torchrl.embedding import EmbeddingConditioning
from srtd_torchrl.embedding.diagnostics import embedding_diagnostics
from srtd_torchrl.embedding.online_diagnostics import RecordingContext, online_embedding_report
from srtd_torchrl.envs import available_suites
from srtd_torchrl.envs.suites import env_settings
from srtd_torchrl.errors import MixError, SrtdError, exit_on_bad_input
from srtd_torchrl.evaluation import SuiteEvaluator
from srtd_torchrl.folder_lock import FolderLock
from srtd_torchrl.methods import OfflineMethod
from srtd_torchrl.modules import TASK_CONTEXT, ObservationNormalizer, make_normalizer
from srtd_torchrl.stages import StageCache, StageContext, build_stages, run_stages
from srtd_torchrl.threads import set_threads
from srtd_torchrl.trainers import OfflineTrainer
from srtd_torchrl.trainers.run_identity import claim_run
from srtd_torchrl.versions import package_versions, source_fingerprint

RESULTS = "results.json"
ONE_HOT_LED = ("one_hot", "one_hot_embedding", "one_hot_return_rank",
               "one_hot_return_rank_embedding")  # contexts that start with the one-hot id
CHANGING_CONTEXTS = (EmbeddingConditioning, EpisodeMeanConditioning)  # online contexts that move within an episode


@dataclass
class TrainingSetup:
    """Everything a run is built from, before the first update; ``stage_report`` is what the stages add to
    ``results.json``."""

    mix: MixData
    conditioning: Conditioning
    buffer: TensorDictReplayBuffer
    method: OfflineMethod
    evaluator: SuiteEvaluator
    updates: int
    device: torch.device
    threads: int
    zero_shot: SuiteEvaluator | None = None
    stage_report: dict[str, Any] = field(default_factory=dict)


def updates_for(cfg: DictConfig) -> int:
    """The scale's update budget for the chosen method (``scale.train.updates``)."""
    budget = cfg.scale.train.updates
    return int(budget.get(cfg.method.name, budget.default))


METHOD_KEYS = ("name", "conditioning", "elite_fraction", "stages", "agent")  # a method config's top level


def check_method_keys(method: DictConfig) -> None:
    """A method config has only :data:`METHOD_KEYS` at its top: an agent's setting put beside them (as the
    layout before ``agent`` and ``stages`` had it) would be silently ignored."""
    for key in method:
        if key not in METHOD_KEYS:
            raise SrtdError(f"conf/method/{method.name}.yaml", str(key), f"not a key of a method (expected "
                            f"{', '.join(METHOD_KEYS)}); the agent's settings go under agent (method.agent.{key}), "
                            "a stage's under stages.<stage>")


def build_method(cfg: DictConfig, *, observation_dim: int, context_dim: int, action_dim: int,
                 normalizer: ObservationNormalizer | None) -> OfflineMethod:
    """Instantiate ``method.agent`` (its ``_target_``, with its ``loss`` as a partial)."""
    spec = OmegaConf.to_container(cfg.method.agent, resolve=True)
    try:
        return hydra.utils.instantiate(spec, observation_dim=observation_dim, context_dim=context_dim,
                                       action_dim=action_dim, normalizer=normalizer, _convert_="all")
    except InstantiationException as err:
        if isinstance(err.__cause__, ValueError):  # a setting the method or its loss refused
            raise SrtdError(f"conf/method/{cfg.method.name}.yaml", "agent", str(err.__cause__)) from None
        raise


def load_checked_mix(cfg: DictConfig) -> MixData:
    """The run's mix from the store, refused where it was collected at another episode length or on other
    configurations than the env evaluates on."""
    mix = load_mix(DatasetStore(cfg.data_root), composed_mix(cfg.dataset), suite=cfg.env.name)
    first = mix.datasets[0]
    if first.metadata.max_episode_steps != cfg.env.max_episode_steps:
        raise SrtdError(first.path / "dataset.json", "max_episode_steps",
                        f"{first.metadata.max_episode_steps}, but env.max_episode_steps is "
                        f"{cfg.env.max_episode_steps} (use the scale the data was collected at)")
    if "configurations" in cfg.env and configurations_of(first.metadata) != cfg.env.configurations:
        raise SrtdError(first.path / "dataset.json", "extra.configurations",
                        f"{configurations_of(first.metadata)!r}, but env.configurations is "
                        f"{cfg.env.configurations!r} (evaluate on the configurations the data was collected on)")
    batch_size = int(cfg.scale.train.batch_size)
    if batch_size > mix.data.batch_size[0]:
        raise MixError(mix.spec.source, "batch_size", f"got {batch_size}, expected 1..{mix.data.batch_size[0]} "
                       "(the number of transitions in the mix)")
    return mix


def check_evaluation(cfg: DictConfig) -> None:
    """The zero-shot suite exists and the method can meet unseen tasks; per-task normalization has the task id."""
    if cfg.zero_shot is not None and cfg.zero_shot not in available_suites():
        raise SrtdError("conf/train.yaml", "zero_shot",
                        f"got {cfg.zero_shot!r}, expected null or one of {list(available_suites())}")
    conditioning = cfg.method.conditioning
    if cfg.zero_shot and conditioning not in LABEL_FREE_CONDITIONINGS:
        raise SrtdError("conf/train.yaml", "zero_shot", f"{cfg.method.name} conditions on {conditioning}, "
                        "which needs task ids that unseen tasks do not have; use a conditioning in "
                        f"{list(LABEL_FREE_CONDITIONINGS)} (te, srtd, srtd_id, srtd_hca)")
    if conditioning in STEERED_CONDITIONINGS and cfg.method.get("elite_fraction") is None:
        raise SrtdError(f"conf/method/{cfg.method.name}.yaml", "elite_fraction", f"missing: conditioning "
                        f"{conditioning!r} needs the share of each task's best episodes that give its online context "
                        "(e.g. +method.elite_fraction=0.2)")
    if cfg.scale.train.normalize_observations == "per_task" and conditioning not in ONE_HOT_LED:
        raise SrtdError(f"conf/scale/{cfg.scale.name}.yaml", "train.normalize_observations",
                        f"'per_task' picks each task's statistics by the one-hot id, which conditioning "
                        f"{conditioning!r} does not give the agent; expected 'none' or 'global', or a conditioning "
                        f"in {ONE_HOT_LED}")


def prepare(cfg: DictConfig, run_dir: Path, *, progress: bool = True) -> TrainingSetup:
    """Check and load everything, run the method's stages, and build the agent and its evaluators."""
    check_settings(cfg, TRAIN_SETTINGS, root="conf/train.yaml")
    check_method_keys(cfg.method)
    threads = set_threads(cfg.threads)
    set_flush_denormal(bool(cfg.flush_denormal))  # threads inherit it only if set before they start: first thing
    device = resolve_device(str(cfg.device))
    set_matmul_precision(str(cfg.matmul_precision), device=device)
    check_network_precision(str(cfg.method.agent.get("precision", "fp32")), device=device,
                            where=f"conf/method/{cfg.method.name}.yaml")
    torch.manual_seed(int(cfg.seed))
    mix = load_checked_mix(cfg)
    check_evaluation(cfg)
    stages = build_stages(cfg.method)
    claim_run(cfg, run_dir, updates=updates_for(cfg), data=mix.fingerprint)  # the last check: stages write after it

    cache = StageCache(cfg.stage_cache) if cfg.get("stage_cache") else None
    context = StageContext(mix=mix, data=mix.data, seed=int(cfg.seed), device=device, scale=cfg.scale, env=cfg.env,
                           progress=progress, log=bool(cfg.logger.backend), cache=cache)
    run_stages(stages, context, run_dir, after_conditioning=False)
    conditioning = make_conditioning(cfg.method.conditioning, num_tasks=mix.suite.num_tasks,
                                     embedding=context.embedding, data=mix.data,
                                     elite_fraction=cfg.method.get("elite_fraction"))
    conditioning.annotate(mix.data)
    if cfg.method.conditioning in STEERED_CONDITIONINGS:  # which episodes the online code came from
        context.report["elite_codes"] = {mix.suite.tasks[task]: chosen
                                         for task, chosen in conditioning.selection.items()}
    if cfg.method.conditioning in EMBEDDING_CONDITIONINGS and cfg.method.conditioning != "embedding":
        # the agent's context is made from z but is not z: what it carries, beside what z carries
        context.report["context_diagnostics"] = embedding_diagnostics(mix.data, z=mix.data.get(TASK_CONTEXT),
                                                                      seed=int(cfg.seed))
    run_stages(stages, context, run_dir, after_conditioning=True)

    buffer = memmap_buffer(context.data, batch_size=int(cfg.scale.train.batch_size), seed=int(cfg.seed))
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
                         context.report)


def method_label(cfg: DictConfig, overrides: list[str]) -> str:
    """The method's name plus its command-line ``method.*`` overrides, less the ``agent.`` or ``stages.`` that
    starts them, e.g. ``srtd[embedding.n=8]`` for ``method.stages.embedding.n=8``.

    ``srtd-summarize`` groups runs by this label, so a sweep over ``n`` gives one column per ``n``.
    """
    changed = sorted(o.split("method.", 1)[1] for o in overrides if o.lstrip("+~").startswith("method."))
    changed = [c.removeprefix("agent.").removeprefix("stages.") for c in changed]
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
    recorder = RecordingContext(context) if isinstance(setup.conditioning, CHANGING_CONTEXTS) else None
    final = setup.evaluator.evaluate(setup.method.policy, recorder or context)
    online_embedding = None
    if recorder is not None:  # where the agent's own context lands, against its task's training contexts
        online_embedding = online_embedding_report(recorder, train_z=setup.mix.data.get(TASK_CONTEXT),
                                                   train_task=setup.mix.data.get("task_id"),
                                                   names=list(setup.mix.suite.tasks))
    elif isinstance(context, NearestEliteContext):  # how often the agent's own z picked its own task's elite code
        online_embedding = context.report(list(setup.mix.suite.tasks))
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
        "datasets": setup.mix.fingerprint,
        **final.as_dict(),
        "headline": headline(final, setup.mix),
        **setup.stage_report,  # embedding_stage, embedding_diagnostics, imagination_quality, ...
        "online_embedding": online_embedding,
        "updates": outcome.updates,
        "resumed_from": outcome.resumed_from,
        "train_wall_time_s": outcome.wall_time_s,  # the whole run's, over every session that trained it
        "wall_time_s": time.perf_counter() - began,  # this session's training and final evaluation
        "last_losses": outcome.last_losses,
        "evaluations": outcome.evaluations,
        "package_versions": package_versions(),
        "source": source_fingerprint(),  # the package's code, file by file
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
