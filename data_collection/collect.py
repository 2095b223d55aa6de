"""``srtd-collect``: behaviour data for every task of a suite, written to the dataset store.

Per task: run the behaviour source (``behavior=sac``, the paper's path, or ``behavior=scripted``)
to completion, resuming from its last checkpoint, then write each quality's dataset. A task
whose datasets all exist is skipped; each dataset appears atomically. The work folder
``<data_root>/.collect/<suite>/<task>/<behavior>-seed<seed>/`` holds the stream, the snapshots,
the checkpoints and ``state.json``; a lock there keeps a second collector off the same task.

Examples::

    srtd-collect behavior=scripted scale=small data_root=data
    srtd-collect scale=paper tasks='[reach-v3,push-v3]'
    srtd-collect -m 'tasks=[reach-v3],[push-v3]' hydra/launcher=local_parallel   # one job per task
"""

from __future__ import annotations

import logging
import shutil
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import hydra
from omegaconf import DictConfig, ListConfig, OmegaConf

from data_collection.datasets import DatasetBuilder
from data_collection.episodes import Policy
from data_collection.lock import TaskLock
from data_collection.sac import run_sac, sac_policy
from data_collection.scripted import run_scripted, scripted_policy
from data_collection.state import CollectionState, PoolEntry
from data_collection.stream import EpisodeStream
from srtd_torchrl.config import HYDRA_CONFIG_PATH
from srtd_torchrl.config_checks import COLLECT_SETTINGS, check_settings
from srtd_torchrl.data import DatasetMetadata, DatasetStore, format_listing
from srtd_torchrl.data.dataset import TEMP_MARK
from srtd_torchrl.data.format import QUALITIES
from srtd_torchrl.envs import Suite, get_suite
from srtd_torchrl.envs.suites import env_settings
from srtd_torchrl.errors import SrtdError, exit_on_bad_input
from srtd_torchrl.threads import set_threads
from srtd_torchrl.trainers.run_identity import differences, flat_settings, in_todays_terms

log = logging.getLogger("srtd-collect")
BEHAVIORS = ("sac", "scripted")
BUDGET_SETTINGS = ("total_steps", "checkpoint_every")  # a resumed source may change these: the data stays the same


def collection_settings(cfg: DictConfig) -> dict[str, Any]:
    """The settings a task's stream is recorded under: the env's and the behaviour source's, less its budget."""
    behavior = cfg.behavior
    return flat_settings({"env": env_settings(cfg.env),
                          f"scale.{behavior}": OmegaConf.to_container(cfg.scale[behavior], resolve=True)},
                         skip=tuple(f"scale.{behavior}.{key}" for key in BUDGET_SETTINGS))


def _resumable(state: CollectionState, settings: dict[str, Any], path: Path) -> CollectionState:
    """``state``, when its stream was recorded under ``settings``; else a clear refusal, nothing changed."""
    if not state.settings:
        raise SrtdError(path, "settings", "none recorded (an earlier version's collection); finish it with that "
                        "version, or delete this work folder to collect the task again")
    changed = differences(in_todays_terms(state.settings, settings), settings)
    if changed:
        raise SrtdError(path, "settings", "this task's collection was recorded under other settings ("
                        + "; ".join(changed) + "); rerun with them, or use another data_root")
    return state


def collect_task(task: str, *, qualities: list[str], seed: int, suite: Suite, store: DatasetStore,
                 cfg: DictConfig) -> None:
    """Collect (or finish collecting) the ``qualities`` of ``task``; ``cfg`` gives behavior, env and scale."""
    if all(store.exists(suite.name, task, q) for q in qualities):
        log.info("%s: all of %s already in %s, skipped", task, qualities, store.root)
        return
    behavior = cfg.behavior
    work_dir = store.root / ".collect" / suite.name / task / f"{behavior}-seed{seed}"
    env_kwargs = env_settings(cfg.env)
    make_env: Callable[[], gym.Env] = partial(suite.make_env, task, **env_kwargs)
    with TaskLock(work_dir):
        state_path, settings = work_dir / "state.json", collection_settings(cfg)
        if state_path.exists():
            state = _resumable(CollectionState.load(state_path), settings, state_path)
        else:
            state = CollectionState(task, behavior, seed, settings=settings)
        if not state.finished:
            if state.num_timesteps:
                log.info("%s: resuming %s from step %d (%d episodes)",
                         task, behavior, state.num_timesteps, state.episodes)
            source = run_sac if behavior == "sac" else run_scripted
            source(task=task, make_env=make_env, work_dir=work_dir, state=state,
                   cfg=cfg.scale[behavior], save=lambda: state.save(state_path))
        builder = DatasetBuilder(
            state=state, stream=EpisodeStream(work_dir / "stream").episodes(), make_env=make_env,
            policy_for=_policy_factory(behavior, task, work_dir, suite.action_dim,
                                       correlation=float(cfg.scale.scripted.get("noise_correlation", 0.0))),
            sizes=dict(cfg.scale.episodes), cfg=cfg.scale.datasets,
        )
        for quality in qualities:
            if store.exists(suite.name, task, quality):
                continue
            episodes = builder.build(quality)
            used = sorted({int(i) for e in episodes for i in e["behavior_id"].unique()})
            meta = DatasetMetadata(
                suite=suite.name, task=task, task_id=suite.task_id(task), quality=quality,
                observation_dim=suite.observation_dim, action_dim=suite.action_dim,
                max_episode_steps=int(cfg.env.max_episode_steps), reward_transform=cfg.env.reward_transform,
                behavior_source=behavior, seed=seed,
                behavior_policies=tuple(state.entry(i).as_behavior_policy() for i in used),
                extra={**builder.criteria(), "scale": cfg.scale.name, "benchmark_seed": int(cfg.env.benchmark_seed),
                       **({"configurations": cfg.env.configurations} if "configurations" in cfg.env else {}),
                       "target_episodes": int(cfg.scale.episodes[quality]),
                       "dataset_rules": OmegaConf.to_container(cfg.scale.datasets)},
            )
            _remove_killed_writes(store.path(suite.name, task, quality))
            dataset = store.write(episodes, meta)
            log.info("%s %s: %d episodes, %d transitions", task, quality,
                     dataset.metadata.num_episodes, dataset.metadata.num_transitions)


def _remove_killed_writes(dataset: Path) -> None:
    """Delete the unfinished ``.<quality>.tmp-*`` folders of ``dataset``: a killed collector's writes of it. Only
    the holder of the task's lock writes the task's datasets, so none of them is a live write."""
    for leftover in dataset.parent.glob(f".{dataset.name}{TEMP_MARK}*"):
        log.info("%s: removing an unfinished write a killed collector left (%s)", dataset, leftover.name)
        shutil.rmtree(leftover, ignore_errors=True)


def _policy_factory(behavior: str, task: str, work_dir: Path, action_dim: int, *, correlation: float = 0.0
                    ) -> Callable[[PoolEntry, int], Policy]:
    if behavior == "sac":
        return lambda entry, seed: sac_policy(work_dir, entry, seed=seed)
    return lambda entry, seed: scripted_policy(task, entry, action_dim=action_dim, seed=seed, correlation=correlation)


def _names(cfg: DictConfig, key: str, expected: str) -> list[str]:
    """A list of names from the config; one name on its own (``tasks=reach-v3``) is a list of one."""
    value = cfg[key]
    if isinstance(value, str):
        return [value]
    names = OmegaConf.to_container(value) if isinstance(value, ListConfig) else value
    if not isinstance(names, list) or not names or not all(isinstance(name, str) for name in names):
        raise SrtdError("conf/collect.yaml", key, f"got {names!r}, expected {expected}")
    return names


def run_collection(cfg: DictConfig) -> DatasetStore:
    """Validate the config, then collect every requested task in turn."""
    check_settings(cfg, COLLECT_SETTINGS, root="conf/collect.yaml")
    set_threads(cfg.threads, where="conf/collect.yaml")
    if cfg.behavior not in BEHAVIORS:
        raise SrtdError("conf/collect.yaml", "behavior", f"got {cfg.behavior!r}, expected one of {BEHAVIORS}")
    qualities = _names(cfg, "qualities", f"a subset of {list(QUALITIES)}")
    unknown = [q for q in qualities if q not in QUALITIES]
    if unknown:
        raise SrtdError("conf/collect.yaml", "qualities", f"unknown {unknown}, expected a subset of {list(QUALITIES)}")
    suite = get_suite(cfg.env.name)
    tasks = list(suite.tasks) if cfg.tasks is None else _names(cfg, "tasks", "task names, or null for every task")
    for task in tasks:
        suite.task_id(task)  # fail on an unknown task before any work
    store = DatasetStore(cfg.data_root)
    for task in tasks:
        collect_task(task, qualities=qualities, seed=int(cfg.seed), suite=suite, store=store, cfg=cfg)
    print(format_listing([e for e in store.entries() if e.suite == suite.name and e.task in tasks]))
    return store


@hydra.main(config_path=HYDRA_CONFIG_PATH, config_name="collect", version_base="1.3")
@exit_on_bad_input("srtd-collect")
def main(cfg: DictConfig) -> None:
    run_collection(cfg)


if __name__ == "__main__":
    main()
