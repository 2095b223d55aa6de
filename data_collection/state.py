"""The persistent state of one task's collection: the behaviour pool and where the run stands.

Saved as ``state.json`` in the task's work folder after every checkpoint (atomically), so a
killed collector resumes from it; see :mod:`data_collection.stream` for the episode record.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from data_collection.evaluation import PolicyScore
from srtd_torchrl.atomic import write_json_atomic
from srtd_torchrl.data.metadata import BehaviorPolicy
from srtd_torchrl.errors import DatasetError


@dataclass
class PoolEntry:
    """One behaviour policy of the pool.

    Args:
        id: its ``behavior_id``.
        name: readable name.
        kind: ``"learner"`` (the training agent over a span of steps) or ``"snapshot"`` (frozen).
        training_step: environment steps of training behind it (end of the span for a learner).
        success_rate: success at the last step of an episode, measured (evaluation for snapshots,
            the span's own episodes for learners).
        success_any: success at any step, measured the same way.
        mean_return: mean return, measured the same way.
        artifact: saved weights of a SAC snapshot, relative to the work folder.
        noise: action noise of a scripted snapshot (None: uniform random actions).
        episodes_before: stream episodes recorded when the snapshot was taken.
        episodes: how many episodes the measured figures are over.
    """

    id: int
    name: str
    kind: str
    training_step: int | None = None
    success_rate: float | None = None
    success_any: float | None = None
    mean_return: float | None = None
    artifact: str | None = None
    noise: float | None = None
    episodes_before: int | None = None
    episodes: int = 0

    def record_score(self, score: PolicyScore) -> None:
        """Store an evaluation's figures."""
        self.success_rate, self.success_any = score.success_rate, score.success_any
        self.mean_return, self.episodes = score.mean_return, score.episodes

    def add_episode_result(self, *, success_last: bool, success_any: bool, episode_return: float) -> None:
        """Fold one more episode into the running means (how learner spans are measured)."""
        n = self.episodes
        mean = lambda old, new: ((old or 0.0) * n + new) / (n + 1)  # noqa: E731
        self.success_rate = mean(self.success_rate, float(success_last))
        self.success_any = mean(self.success_any, float(success_any))
        self.mean_return = mean(self.mean_return, episode_return)
        self.episodes = n + 1

    def as_behavior_policy(self) -> BehaviorPolicy:
        return BehaviorPolicy(
            id=self.id, name=self.name, training_step=self.training_step,
            mean_return=self.mean_return, success_rate=self.success_rate,
        )


@dataclass
class CollectionState:
    """Where one task's collection stands.

    Args:
        task: task name.
        source: ``"sac"`` or ``"scripted"``.
        seed: the run's seed.
        num_timesteps: environment steps taken by the source (SAC: training steps).
        episodes: episodes in the stream.
        chunks: stream chunks that belong to this state (later ones are dropped on resume).
        checkpoint: the SB3 checkpoint files of this state, relative to the work folder.
        pool: the behaviour policies so far.
        medium_id: pool id of the medium policy; ``medium_met`` says if it met its criterion.
        medium_episode: stream episodes up to and including the first success (the MR pool).
        expert_id: pool id of the expert policy; ``expert_met`` says if it met its criterion.
        best_return: best evaluation return of any snapshot (normalizes drone returns).
        finished: the source is done; only datasets remain to be written.
        settings: what the stream was recorded under (``collect.collection_settings``); a resume
            under other settings is refused.
    """

    task: str
    source: str
    seed: int
    num_timesteps: int = 0
    episodes: int = 0
    chunks: int = 0
    checkpoint: dict[str, str] = field(default_factory=dict)
    pool: list[PoolEntry] = field(default_factory=list)
    medium_id: int | None = None
    medium_met: bool = False
    medium_episode: int | None = None
    expert_id: int | None = None
    expert_met: bool = False
    best_return: float | None = None
    finished: bool = False
    settings: dict[str, Any] = field(default_factory=dict)

    def entry(self, policy_id: int) -> PoolEntry:
        return next(e for e in self.pool if e.id == policy_id)

    def snapshots(self) -> list[PoolEntry]:
        return [e for e in self.pool if e.kind == "snapshot"]

    def add(self, **kwargs: Any) -> PoolEntry:
        entry = PoolEntry(id=len(self.pool), **kwargs)
        self.pool.append(entry)
        return entry

    def settle_criteria(self) -> None:
        """Name stand-ins for a medium or expert policy the budget ended without.

        Medium stand-in: the earliest snapshot with a non-zero evaluation success rate, else the
        middle snapshot; the MR pool is then the stream before it. Expert stand-in: the best
        snapshot (success rate, then return) taken at or after the medium one.
        """
        snapshots = self.snapshots()
        if not snapshots:
            raise DatasetError(f"collection of {self.task}", "pool", "no snapshot was taken; raise the step budget")
        if self.medium_id is None:
            scored = [e for e in snapshots if (e.success_rate or 0.0) > 0.0]
            medium = scored[0] if scored else snapshots[len(snapshots) // 2]
            self.medium_id, self.medium_met = medium.id, False
            self.medium_episode = max(medium.episodes_before or 0, 1)
        if self.expert_id is None:
            later = [e for e in snapshots if e.id >= self.medium_id]
            best = max(later, key=lambda e: (e.success_rate or 0.0, e.mean_return or 0.0))
            self.expert_id, self.expert_met = best.id, False
        returns = [e.mean_return for e in snapshots if e.mean_return is not None]
        self.best_return = max(returns) if returns else None

    def save(self, path: Path) -> None:
        write_json_atomic(path, dataclasses.asdict(self))

    @classmethod
    def load(cls, path: Path) -> CollectionState:
        try:
            raw = json.loads(path.read_text())
            raw["pool"] = [PoolEntry(**entry) for entry in raw["pool"]]
            return cls(**raw)
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            raise DatasetError(path, None, f"unreadable collection state ({err}); delete it to start over") from None
