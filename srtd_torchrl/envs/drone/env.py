"""The six drone-navigation tasks as Gymnasium envs (appendix A.2).

Observation: the lidar ring divided by ``max_range`` (``rays`` values), position, velocity,
attitude (roll, pitch, yaw) and the goal relative to the drone (the appendix lists the first
four; an agent needs the goal to find it, so it is appended). Wind is never observed.
Action: a 3-D acceleration in ``[-1, 1]^3`` (times ``max_acceleration``), held for 0.5 s.
Reward: appendix eq. (1), the decrease of the distance to the goal, ``min(delta - 0.1, 0)`` on
a collision. Reaching the goal (within ``goal_radius``) draws a new one; ``info["success"]``
says a goal was reached at this step. Episodes have ``max_episode_steps`` steps and end by
truncation only.

Configurations: like Meta-World's, each task has 50 fixed episode configurations (a start and
a goal sequence, seeded by ``benchmark_seed`` and the index); episode ``e`` after
``reset(seed=s)`` uses a seeded permutation of them, and ``options={"config_index": k}`` forces one.

Example:
    >>> env = DroneNavigationEnv("indoor-gt-wind", task_id=3, num_tasks=6, max_episode_steps=5)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((28,), (3,))
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from srtd_torchrl.envs.drone.maps import build_map
from srtd_torchrl.envs.drone.physics import DroneSimulator
from srtd_torchrl.envs.rewards import make_reward_transform
from srtd_torchrl.errors import EnvError

DRONE_TASKS = ("indoor-complex", "indoor-complex-wind", "indoor-gt", "indoor-gt-wind", "indoor-cloud",
               "indoor-pyramid-wind")
WIND_SCALE = 1.0  # m/s of the vortex wind (eq. 2) in the *-wind tasks
NUM_CONFIGURATIONS = 50
GOALS_PER_EPISODE = 64


def task_map_and_wind(task: str) -> tuple[str, float]:
    if task not in DRONE_TASKS:
        raise EnvError("drone", "task", f"unknown task {task!r}, expected one of {list(DRONE_TASKS)}")
    name = task.removeprefix("indoor-").removesuffix("-wind")
    return name, WIND_SCALE if task.endswith("-wind") else 0.0


class DroneNavigationEnv(gym.Env):
    """One drone task on the embedded MuJoCo simulator.

    Args:
        task: one of :data:`DRONE_TASKS`.

    Keyword Args:
        task_id: index in the suite.
        num_tasks: suite size.
        max_episode_steps: steps per episode.
        reward_transform: ``raw`` (eq. 1 as is; the default), ``scaled`` or ``relative``.
        benchmark_seed: seed of the 50 configurations.
        rays: lidar rays.
        goal_radius: distance at which a goal counts as reached.
        simulator: a ready :class:`DroneSimulator` (the AirSim backend passes its own stepping).
    """

    metadata = {"render_modes": []}

    def __init__(self, task: str, *, task_id: int, num_tasks: int, max_episode_steps: int = 200,
                 reward_transform: str = "raw", benchmark_seed: int = 0, rays: int = 16, goal_radius: float = 0.6
                 ) -> None:
        map_name, wind = task_map_and_wind(task)
        self.task, self.task_id, self.num_tasks = task, task_id, num_tasks
        self.max_episode_steps, self.goal_radius, self.benchmark_seed = max_episode_steps, goal_radius, benchmark_seed
        self.reward_transform = make_reward_transform(reward_transform)
        self.world = build_map(map_name)
        self.sim = DroneSimulator(self.world, rays=rays, wind_scale=wind)
        low = np.full(rays + 12, -np.inf, np.float32)
        self.observation_space = gym.spaces.Box(low, -low, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self._order = np.random.default_rng(0).permutation(NUM_CONFIGURATIONS)
        self._episode = 0
        self._goals: list[np.ndarray] = []
        self._last_action = np.zeros(3)

    def configuration(self, index: int) -> tuple[np.ndarray, list[np.ndarray]]:
        """Start position and goal sequence of configuration ``index``."""
        rng = np.random.default_rng([self.benchmark_seed, index, self.task_id])
        start = self.world.sample_free(rng, margin=0.6)
        return start, [self.world.sample_free(rng, margin=0.6) for _ in range(GOALS_PER_EPISODE)]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self._order = np.random.default_rng(seed).permutation(NUM_CONFIGURATIONS)
            self._episode = 0
            self.action_space.seed(seed)
        options = options or {}
        if "episode_index" in options:
            self._episode = int(options["episode_index"])
        index = int(options.get("config_index", self._order[self._episode % NUM_CONFIGURATIONS]))
        self._episode += 1
        start, goals = self.configuration(index)
        self._goals, self._goal_index = goals, 0
        self.sim.reset(start, self._goals[0])
        self._t, self._last_action = 0, np.zeros(3)
        self.reward_transform.reset()
        return self._observation(), self._info(0.0, False, False)

    @property
    def goal(self) -> np.ndarray:
        return self._goals[self._goal_index % len(self._goals)]

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        before = float(np.linalg.norm(self.sim.position - self.goal))
        collided = self.sim.step(action)
        after = float(np.linalg.norm(self.sim.position - self.goal))
        self._last_action = action
        reward, truncated, info = self.account(before, after, collided)
        return self._observation(), reward, False, truncated, info

    def account(self, before: float, after: float, collided: bool) -> tuple[float, bool, dict[str, Any]]:
        """The bookkeeping of one step, shared with the AirSim backend: the reward of eq. (1) from the
        goal distances ``before`` and ``after`` (``min(delta - 0.1, 0)`` on a collision), a new goal when
        this one was reached, the step count; returns ``(reward, truncated, info)``."""
        raw = before - after  # eq. (1)
        if collided:
            raw = min(raw - 0.1, 0.0)
        reached = after < self.goal_radius
        if reached:
            self._goal_index += 1
            self.sim.set_goal(self.goal)
        self._t += 1
        return self.reward_transform(raw), self._t >= self.max_episode_steps, self._info(raw, reached, collided)

    def _observation(self) -> np.ndarray:
        sim = self.sim
        return np.concatenate([sim.lidar() / sim.max_range, sim.position, sim.velocity,
                               sim.attitude(self._last_action), self.goal - sim.position]).astype(np.float32)

    def _info(self, raw: float, reached: bool, collided: bool) -> dict[str, np.generic]:
        return {"raw_reward": np.float32(raw), "success": np.bool_(reached), "collision": np.bool_(collided),
                "task_id": np.int64(self.task_id), "goals_reached": np.int64(self._goal_index)}
