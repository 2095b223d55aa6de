"""``behavior=scripted``: Meta-World's scripted policies with graded action noise as behaviour source.

Gives the same quality tiers as SAC training in minutes, for tests and CPU-sized experiments;
datasets say ``behavior_source: scripted``. The "training stream" walks the configured noise
levels from noisiest to cleanest (``None`` = uniform random actions), ``episodes_per_level``
episodes each; each level is a snapshot, evaluated when reached. As with SAC, the medium policy
is the level of the first successful stream episode and the expert the first level whose
evaluation success reaches ``expert_success``. Noise of episode ``e`` is seeded by ``(seed, e)``,
so a resumed run records exactly what an uninterrupted one would.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
from omegaconf import DictConfig
from tqdm import tqdm

from data_collection.episodes import Policy, record_episode
from data_collection.evaluation import evaluate_policy
from data_collection.policies import ScriptedPolicy
from data_collection.state import CollectionState, PoolEntry
from data_collection.stream import EpisodeStream


class RandomPolicy:
    """Uniform random actions in [-1, 1]^act_dim."""

    def __init__(self, action_dim: int, *, seed: int) -> None:
        self.action_dim = action_dim
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)


def scripted_policy(task: str, entry: PoolEntry, *, action_dim: int, seed: int, correlation: float = 0.0) -> Policy:
    """The policy of a scripted pool entry (``correlation``: its noise's AR(1) coefficient)."""
    if entry.noise is None:
        return RandomPolicy(action_dim, seed=seed)
    return ScriptedPolicy(task, noise=entry.noise, seed=seed, correlation=correlation)


def run_scripted(
    *,
    task: str,
    make_env: Callable[[], gym.Env],
    work_dir: Path,
    state: CollectionState,
    cfg: DictConfig,
    save: Callable[[], None],
) -> None:
    """Advance ``state`` level by level until the expert is found or the levels run out."""
    env, eval_env = make_env(), make_env()
    stream = EpisodeStream(work_dir / "stream")
    stream.truncate(state.chunks)
    levels = list(cfg.noise_levels)
    steps = env.max_episode_steps
    with tqdm(total=len(levels) * cfg.episodes_per_level * steps, initial=state.num_timesteps,
              unit="step", desc=f"{task} scripted", dynamic_ncols=True) as bar:
        action_dim = env.action_space.shape[0]
        for level_index in range(state.chunks, len(levels)):
            noise = levels[level_index]
            correlation = float(cfg.noise_correlation)
            name = "random" if noise is None else f"scripted-noise-{noise}"
            name += f"-rho{correlation}" if correlation and noise is not None else ""
            entry = state.add(
                name=name, kind="snapshot",
                training_step=state.num_timesteps, noise=noise, episodes_before=state.episodes,
            )
            score = evaluate_policy(eval_env, scripted_policy(task, entry, action_dim=action_dim, seed=state.seed,
                                                              correlation=correlation), episodes=cfg.eval_episodes)
            entry.record_score(score)
            episodes = []
            for _ in range(cfg.episodes_per_level):
                policy = scripted_policy(task, entry, action_dim=action_dim, seed=state.seed * 100_003 + state.episodes,
                                         correlation=correlation)
                episode = record_episode(env, policy, behavior_id=entry.id, seed=state.seed,
                                         options={"episode_index": state.episodes})
                episodes.append(episode)
                state.episodes += 1
                state.num_timesteps += episode.batch_size[0]
                if state.medium_id is None and bool(episode["next", "success"].any()):
                    state.medium_id, state.medium_met, state.medium_episode = entry.id, True, state.episodes
                bar.update(episode.batch_size[0])
            bar.set_postfix(level=entry.name, success=f"{score.success_rate:.2f}")
            state.chunks = stream.append(episodes)
            if state.expert_id is None and score.success_rate >= cfg.expert_success:
                state.expert_id, state.expert_met = entry.id, True
            save()
            if state.expert_met:
                break
    state.settle_criteria()
    state.finished = True
    save()
