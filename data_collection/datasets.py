"""Turn a finished behaviour source into the MR, ME, RP and MIX-EPI datasets of one task.

* **MR** (Medium-Replay): stream episodes up to and including the first success, i.e. what the
  agent saw until the medium policy was obtained; ``size`` of them drawn reproducibly (kept in
  stream order) when there are more, all of them when there are fewer.
* **ME** (Medium-Expert): ``round(size * me_expert_fraction)`` episodes of the expert policy, the
  rest from the snapshots between medium and expert (the medium one when there are none), in turn.
* **RP** (Replay): ``round(size * rp_mr_fraction)`` episodes drawn from the MR pool, the rest
  made the ME way (appendix A.1: "we mix the datasets of MR and ME").
* **MIX-EPI**: the acting policy rotates through every snapshot (ordered by measured success)
  every ``mixepi_rotation_steps`` steps, each episode starting at the next snapshot.

Snapshot rollouts sample actions (SAC: stochastic policy). Every dataset's ``extra`` says which
criteria were met and which snapshot stood in otherwise.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
from omegaconf import DictConfig
from tensordict import TensorDict

from data_collection.episodes import Policy, record_episode
from data_collection.state import CollectionState, PoolEntry

QUALITY_SEED_OFFSET = {"MR": 1, "ME": 2, "RP": 3, "MIX-EPI": 4}

class DatasetBuilder:
    """Builds each quality's episodes from a finished :class:`CollectionState`.

    Args:
        state: the finished source state.
        stream: its recorded episodes, in order.
        make_env: builds a fresh env of the task.
        policy_for: ``(entry, seed) -> policy`` for snapshot entries.
        sizes: target episodes per quality.
        cfg: ``me_expert_fraction``, ``rp_mr_fraction``, ``mixepi_rotation_steps``.
    """

    def __init__(self, *, state: CollectionState, stream: list[TensorDict], make_env: Callable[[], gym.Env],
                 policy_for: Callable[[PoolEntry, int], Policy], sizes: dict[str, int], cfg: DictConfig) -> None:
        if not state.finished:
            raise ValueError("the behaviour source has not finished")
        self.state, self.stream, self.make_env, self.policy_for = state, stream, make_env, policy_for
        self.sizes, self.cfg = sizes, cfg

    def build(self, quality: str) -> list[TensorDict]:
        seed = self.state.seed * 1000 + QUALITY_SEED_OFFSET[quality]
        rng = np.random.default_rng(seed)
        size = int(self.sizes[quality])
        if quality == "MR":
            return self._draw(self.mr_pool(), size, rng)
        if quality == "ME":
            return self._medium_expert(size, seed)
        if quality == "RP":
            drawn = self._draw(self.mr_pool(), round(size * self.cfg.rp_mr_fraction), rng)
            return drawn + self._medium_expert(size - len(drawn), seed)
        return self._mix_within_episode(size, seed)

    def criteria(self) -> dict:
        """What ``dataset.json`` records about the medium and expert criteria."""
        state = self.state
        return {
            "medium": {"criterion": "first successful stream episode", "met": state.medium_met,
                       "policy": state.entry(state.medium_id).name,
                       "stand_in_rule": None if state.medium_met else
                       "earliest snapshot with success > 0, else the middle snapshot"},
            "expert": {"criterion": "snapshot evaluation success >= expert_success", "met": state.expert_met,
                       "policy": state.entry(state.expert_id).name,
                       "stand_in_rule": None if state.expert_met else "best snapshot at or after the medium one"},
            "source_steps": state.num_timesteps,
            "stream_episodes": state.episodes,
            "best_online_return": state.best_return,
        }

    def mr_pool(self) -> list[TensorDict]:
        return self.stream[: self.state.medium_episode]

    @staticmethod
    def _draw(pool: list[TensorDict], size: int, rng: np.random.Generator) -> list[TensorDict]:
        if len(pool) <= size:
            return list(pool)
        return [pool[i] for i in sorted(rng.choice(len(pool), size, replace=False))]

    def _medium_expert(self, size: int, seed: int) -> list[TensorDict]:
        state = self.state
        expert = state.entry(state.expert_id)
        between = [e for e in state.snapshots() if state.medium_id <= e.id < state.expert_id]
        between = between or [state.entry(state.medium_id)]
        n_expert = round(size * self.cfg.me_expert_fraction)
        actors = [expert] * n_expert + [between[i % len(between)] for i in range(size - n_expert)]
        return self._rollouts([[a] for a in actors], seed, rotation=None)

    def _mix_within_episode(self, size: int, seed: int) -> list[TensorDict]:
        ranked = sorted(self.state.snapshots(), key=lambda e: (e.success_rate or 0.0, e.mean_return or 0.0))
        rotations = [ranked[i % len(ranked):] + ranked[: i % len(ranked)] for i in range(size)]
        return self._rollouts(rotations, seed, rotation=int(self.cfg.mixepi_rotation_steps))

    def _rollouts(self, actors: list[list[PoolEntry]], seed: int, *, rotation: int | None) -> list[TensorDict]:
        env = self.make_env()
        policies: dict[int, Policy] = {}
        episodes = []
        for index, sequence in enumerate(actors):
            for entry in sequence:
                if entry.id not in policies:
                    policies[entry.id] = self.policy_for(entry, seed + entry.id)
            rotation_policy = _Rotation(policies, [e.id for e in sequence], every=rotation)
            episodes.append(record_episode(env, rotation_policy, behavior_id=rotation_policy.acting, seed=seed,
                                           options={"episode_index": index}))
        env.close()
        return episodes

class _Rotation:
    """Acts with ``ids[(t // every) % len(ids)]`` at step ``t`` (``ids[0]`` throughout if ``every`` is None)."""

    def __init__(self, policies: dict[int, Policy], ids: list[int], *, every: int | None) -> None:
        self.policies, self.ids, self.every, self.t = policies, ids, every, 0

    def acting(self, t: int) -> int:
        return self.ids[0] if self.every is None else self.ids[(t // self.every) % len(self.ids)]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        action = self.policies[self.acting(self.t)](obs)
        self.t += 1
        return action
