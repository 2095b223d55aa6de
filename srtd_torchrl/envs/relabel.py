"""Rewards of recorded Meta-World episodes under every task's reward function (CDS relabelling).

A 39-d observation does not hold what Meta-World's v3 rewards read (finger pad sites, contacts,
each episode's initial object and gripper positions), so relabelling replays. An episode is
rebuilt in its own task's env from its configuration (the dataset's ``config_index``) and its
actions. Meta-World is deterministic, so the replay revisits every recorded state; the
relabeller checks each replayed observation against the stored one. At every replayed step
the robot's state (the 7 arm and 2 gripper joints, positions and velocities, and the mocap
target) is copied into each target task's env, reset to the same configuration index. The
target's reward is then ``evaluate_state(stored observation, action)``: the target task's goal
and per-episode quantities, the recorded hand and object positions. Relabelling to the episode's
own task gives back the recorded raw reward exactly.

Example:
    >>> relabeller = MetaWorldRelabeller(get_suite("mt10"), max_episode_steps=200)  # doctest: +SKIP
    >>> raw = relabeller.episode_raw_rewards("push-v3", config_index=3, actions=actions,  # doctest: +SKIP
    ...                                      next_observations=next_obs, targets=["push-v3", "reach-v3"])
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from srtd_torchrl.envs.metaworld_env import MetaWorldTaskEnv
from srtd_torchrl.envs.suites import Suite
from srtd_torchrl.errors import DatasetError, EnvError

ROBOT_JOINTS = 9
"""The Sawyer arm's 7 joints and the 2 gripper fingers: the first joints of every v3 model."""

REPLAY_TOLERANCE = 1e-5


class MetaWorldRelabeller:
    """Replays episodes of one Meta-World suite and evaluates any of its tasks' rewards on them.

    Args:
        suite: a Meta-World suite (``mt10``, ``mt50``).

    Keyword Args:
        max_episode_steps: the datasets' episode length.
        benchmark_seed: seed of the 50 configurations (as at collection).
        configurations: their source (as at collection): ``"mt1"`` or ``"benchmark"``.
    """

    def __init__(self, suite: Suite, *, max_episode_steps: int, benchmark_seed: int = 0,
                 configurations: str = "mt1") -> None:
        if getattr(suite.env_factory, "func", suite.env_factory) is not MetaWorldTaskEnv:
            raise EnvError(f"suite {suite.name}", "env", "reward relabelling needs a Meta-World suite (mt10, mt50)")
        self.suite = suite
        self._kwargs = {"max_episode_steps": max_episode_steps, "reward_transform": "raw",
                        "benchmark_seed": benchmark_seed, "configurations": configurations}
        self._envs: dict[str, MetaWorldTaskEnv] = {}

    def _env(self, task: str) -> MetaWorldTaskEnv:
        if task not in self._envs:
            self._envs[task] = self.suite.make_env(task, **self._kwargs)
        return self._envs[task]

    def episode_raw_rewards(
        self, task: str, *, config_index: int, actions: np.ndarray, next_observations: np.ndarray,
        targets: Sequence[str], source: str | Path = "episode",
    ) -> np.ndarray:
        """Raw rewards ``[T, len(targets)]`` of one recorded episode of ``task`` under each target task.

        Raises :class:`~srtd_torchrl.errors.DatasetError` (naming ``source``) when the replay
        does not reproduce the recorded observations.
        """
        if not 0 <= config_index < len(self._env(task).configurations):
            raise DatasetError(source, "config_index", f"got {config_index}, expected 0..49 (a Meta-World episode)")
        replay = self._env(task)
        replay.reset(options={"config_index": config_index})
        others = {t: self._env(t) for t in targets if t != task}
        for env in others.values():
            env.reset(options={"config_index": config_index})
        rewards = np.zeros((len(actions), len(targets)), dtype=np.float64)
        for t, action in enumerate(actions):
            observation, _, _, _, info = replay.step(action)
            if not np.allclose(observation, next_observations[t], atol=REPLAY_TOLERANCE):
                raise DatasetError(source, "config_index", f"replaying the actions diverges from the stored "
                                   f"observations at step {t} (collected with another Meta-World version?)")
            for j, target in enumerate(targets):
                if target == task:
                    rewards[t, j] = info["raw_reward"]
                else:
                    rewards[t, j] = _reward_with_robot_of(others[target], replay, next_observations[t], action)
        return rewards

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()


def _reward_with_robot_of(target: MetaWorldTaskEnv, source: MetaWorldTaskEnv, observation: np.ndarray,
                          action: np.ndarray) -> float:
    inner, robot = target.metaworld_env, source.metaworld_env
    inner.data.qpos[:ROBOT_JOINTS] = robot.data.qpos[:ROBOT_JOINTS]
    inner.data.qvel[:ROBOT_JOINTS] = robot.data.qvel[:ROBOT_JOINTS]
    inner.data.mocap_pos[:] = robot.data.mocap_pos
    inner.data.mocap_quat[:] = robot.data.mocap_quat
    mujoco.mj_forward(inner.model, inner.data)
    reward, _ = inner.evaluate_state(observation.astype(np.float64), action.astype(np.float64))
    return float(reward)
