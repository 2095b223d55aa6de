"""``behavior=sac`` (the paper's path): one Stable-Baselines3 SAC agent per task.

The agent trains on the suite env until a snapshot's evaluation success reaches
``expert_success`` or the step budget ends. Every transition it sees is recorded in the
episode stream with the ``behavior_id`` of the learner span that acted. The policy is
snapshotted at the first successful training episode (the medium policy) and every
``snapshot_every`` steps; each snapshot is evaluated on ``eval_episodes`` configurations.
Each snapshot closes a learner span, so the pool alternates learner spans and snapshots.

Checkpoints (SB3 model and replay buffer, the global RNG states, the stream chunk, then
``state.json``) are taken at episode boundaries every ``checkpoint_every`` steps; a rerun
resumes from the last one and, on one machine, records exactly what an uninterrupted run would.
"""

from __future__ import annotations

import hashlib
import random
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from omegaconf import DictConfig
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import DummyVecEnv
from tensordict import TensorDict
from tqdm import tqdm

from data_collection.episodes import episode_from_steps
from data_collection.evaluation import evaluate_policy
from data_collection.policies import SB3Policy
from data_collection.state import CollectionState, PoolEntry
from data_collection.stream import EpisodeStream
from srtd_torchrl.errors import DatasetError


def sac_policy(work_dir: Path, entry: PoolEntry, *, seed: int) -> SB3Policy:
    """The stochastic policy of a SAC snapshot (data collection samples actions)."""
    return SB3Policy(work_dir / entry.artifact, deterministic=False, seed=seed)


class _Recorder(BaseCallback):
    """Records transitions, takes snapshots and checkpoints while SB3 trains."""

    def __init__(self, run: _SacRun) -> None:
        super().__init__(verbose=0)
        self.run = run

    def _on_step(self) -> bool:
        return self.run.on_step(self.model, self.locals)

    def _on_rollout_start(self) -> None:
        # Called after the previous step was stored in the replay buffer and trained on,
        # so a checkpoint here holds everything up to the episode boundary.
        self.run.on_rollout_start(self.model)


class _SacRun:
    def __init__(self, *, task: str, make_env: Callable[[], gym.Env], work_dir: Path,
                 state: CollectionState, cfg: DictConfig, save: Callable[[], None]) -> None:
        self.task, self.work_dir, self.state, self.cfg, self.save_state = task, work_dir, state, cfg, save
        self.eval_env = make_env()
        self.steps_per_episode = self.eval_env.max_episode_steps
        for folder in ("snapshots", "checkpoints"):
            (work_dir / folder).mkdir(parents=True, exist_ok=True)
        self.stream = EpisodeStream(work_dir / "stream")
        self.stream.truncate(state.chunks)
        self.rows: list[tuple] = []
        self.pending: list[TensorDict] = []
        self.stop = False
        self.bar = tqdm(total=cfg.total_steps, initial=state.num_timesteps, unit="step",
                        desc=f"{task} sac", dynamic_ncols=True)
        if not state.pool:
            state.add(name="sac-learner-0", kind="learner", training_step=0)

    @property
    def learner(self) -> PoolEntry:
        return self.state.pool[-1]

    def on_step(self, model: SAC, local: dict) -> bool:
        info, done = local["infos"][0], bool(local["dones"][0])
        next_obs = info["terminal_observation"] if done else local["new_obs"][0]
        truncated = bool(info.get("TimeLimit.truncated", done))
        self.rows.append((model._last_obs[0], local["actions"][0], next_obs, float(local["rewards"][0]),
                          float(info["raw_reward"]), False, truncated, bool(info["success"]), self.learner.id,
                          int(info.get("config_index", -1))))
        self.state.num_timesteps = model.num_timesteps
        self.bar.update(1)
        if done:
            self._close_episode(model)
        elif model.num_timesteps % self.cfg.snapshot_every == 0:
            self._snapshot(model, "periodic")
        return not (done and self.stop)

    def _close_episode(self, model: SAC) -> None:
        episode = episode_from_steps(self.rows)
        self.rows = []
        self.pending.append(episode)
        self.state.episodes += 1
        success = episode["next", "success"].squeeze(-1)
        self.learner.add_episode_result(success_last=bool(success[-1]), success_any=bool(success.any()),
                                        episode_return=float(episode["next", "reward"].sum()))
        if self.state.medium_id is None and bool(episode["next", "success"].any()):
            self.state.medium_episode = self.state.episodes
            self._snapshot(model, "medium")
        elif model.num_timesteps % self.cfg.snapshot_every == 0:
            self._snapshot(model, "periodic")

    def _snapshot(self, model: SAC, why: str) -> None:
        state, step = self.state, model.num_timesteps
        self.learner.training_step = step
        artifact = f"snapshots/step_{step:08d}.zip"
        model.save(self.work_dir / artifact)
        entry = state.add(name=f"sac-snapshot-step-{step}", kind="snapshot", training_step=step,
                          artifact=artifact, episodes_before=state.episodes)
        policy = SB3Policy(self.work_dir / artifact, deterministic=True, seed=state.seed)
        score = evaluate_policy(self.eval_env, policy, episodes=self.cfg.eval_episodes)
        entry.record_score(score)
        if why == "medium":
            state.medium_id, state.medium_met = entry.id, True
        if state.medium_met and state.expert_id is None and score.success_rate >= self.cfg.expert_success:
            state.expert_id, state.expert_met = entry.id, True
            self.stop = True
        if why != "final" and not self.stop:
            state.add(name=f"sac-learner-{step}", kind="learner", training_step=step)
        self.bar.set_postfix(snapshot_success=f"{score.success_rate:.2f}", medium=state.medium_met)

    def on_rollout_start(self, model: SAC) -> None:
        at_boundary = not self.rows and self.pending
        if at_boundary and model.num_timesteps % self.cfg.checkpoint_every == 0:
            self.checkpoint(model)

    def checkpoint(self, model: SAC) -> None:
        state = self.state
        if self.pending:
            state.chunks = self.stream.append(self.pending)
            self.pending = []
        tag = f"{state.chunks:06d}"
        files = {"model": f"checkpoints/model_{tag}.zip", "replay": f"checkpoints/replay_{tag}.pkl",
                 "rng": f"checkpoints/rng_{tag}.pt"}
        model.save(self.work_dir / files["model"])
        model.save_replay_buffer(self.work_dir / files["replay"])
        torch.save(_global_rng_state(), self.work_dir / files["rng"])
        files |= {f"{name}_sha256": _sha256(self.work_dir / path) for name, path in list(files.items())}
        old, state.checkpoint = state.checkpoint, files
        self.save_state()
        for name, path in old.items():
            if not name.endswith("_sha256") and files.get(name) != path:
                (self.work_dir / path).unlink(missing_ok=True)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _load_checkpoint(work_dir: Path, files: dict[str, str], vec_env: DummyVecEnv) -> SAC:
    """The SB3 model and replay buffer of a checkpoint; a damaged file is named, not half-loaded."""
    for name in ("model", "replay", "rng"):
        path = work_dir / files[name]
        expected = files.get(f"{name}_sha256")
        if not path.is_file() or (expected and _sha256(path) != expected):
            raise DatasetError(path, None, f"unreadable SAC checkpoint (missing or checksum mismatch); delete "
                               f"{work_dir / 'state.json'} to restart this task's collection")
    current = work_dir / files["model"]
    try:
        model = SAC.load(current, env=vec_env, device="cpu")
        current = work_dir / files["replay"]
        model.load_replay_buffer(current)
        return model
    except Exception as err:  # zipfile, pickle and torch raise many types for a damaged file
        raise DatasetError(current, None, f"unreadable SAC checkpoint ({type(err).__name__}: {err}); delete "
                           f"{work_dir / 'state.json'} to restart this task's collection") from None


def _global_rng_state() -> dict:
    """The global RNGs SB3 draws from (actions: torch; replay sampling: numpy; and Python's)."""
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}


def _restore_global_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


def run_sac(
    *,
    task: str,
    make_env: Callable[[], gym.Env],
    work_dir: Path,
    state: CollectionState,
    cfg: DictConfig,
    save: Callable[[], None],
) -> None:
    """Train (or resume) the task's SAC agent, advancing ``state`` until expert or budget."""
    run = _SacRun(task=task, make_env=make_env, work_dir=work_dir, state=state, cfg=cfg, save=save)
    try:
        model = _sac_model(make_env=make_env, work_dir=work_dir, state=state, cfg=cfg)
        remaining = cfg.total_steps - state.num_timesteps
        if remaining > 0 and not run.stop:
            model.learn(total_timesteps=remaining, reset_num_timesteps=False, callback=_Recorder(run),
                        progress_bar=False)
        if not run.stop and state.num_timesteps % cfg.snapshot_every != 0:
            run._snapshot(model, "final")
    finally:
        run.bar.close()
    run.checkpoint(model)
    state.settle_criteria()
    state.finished = True
    save()


def _sac_model(*, make_env: Callable[[], gym.Env], work_dir: Path, state: CollectionState, cfg: DictConfig) -> SAC:
    """A new SAC agent, or the one of ``state``'s checkpoint with the global RNGs where it left them."""
    vec_env = DummyVecEnv([make_env])
    if state.checkpoint:
        model = _load_checkpoint(work_dir, state.checkpoint, vec_env)
    else:
        model = SAC("MlpPolicy", vec_env, seed=state.seed, device="cpu", verbose=0, tensorboard_log=None,
                    **dict(cfg.hyperparameters))
    # Without a logger of its own, every learn() call makes an empty $TMPDIR/SB3-<time> folder;
    # the collection's progress bar and state.json already say what SB3's logger would.
    model.set_logger(Logger(folder=None, output_formats=[]))
    vec_env.seed(state.seed)
    vec_env.set_options({"episode_index": state.episodes})
    if state.checkpoint.get("rng"):
        # SAC.load reseeds the global RNGs; put back where the killed run was, so the resumed
        # run continues exactly as an uninterrupted one would have.
        try:
            _restore_global_rng_state(torch.load(work_dir / state.checkpoint["rng"], weights_only=False))
        except Exception as err:  # torch raises several types for a damaged file
            raise DatasetError(work_dir / state.checkpoint["rng"], None, f"unreadable RNG state ({err})") from None
    return model
