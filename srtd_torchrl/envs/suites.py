"""The registry of environment suites: MT10, MT50 and the drone-navigation suite.

A :class:`Suite` names its tasks in a fixed order (the order defines ``task_id``) and builds one
Gymnasium env per task. Suites are built lazily, once per process.

Example:
    >>> suite = get_suite("mt10")
    >>> suite.tasks[0], suite.task_id("push-v3"), suite.num_tasks
    ('reach-v3', 1, 10)
    >>> env = suite.make_env("push-v3", max_episode_steps=50)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, partial
from typing import Any

import gymnasium as gym
import torch

from srtd_torchrl.errors import EnvError

MT10_TASKS = (
    "reach-v3",
    "push-v3",
    "pick-place-v3",
    "door-open-v3",
    "drawer-open-v3",
    "drawer-close-v3",
    "button-press-topdown-v3",
    "peg-insert-side-v3",
    "window-open-v3",
    "window-close-v3",
)


@dataclass(frozen=True)
class Suite:
    """A named, ordered set of tasks and the factory of their envs.

    Args:
        name: suite name used in configs and in the dataset store (``mt10``).
        tasks: task names; position = ``task_id``.
        env_factory: ``env_factory(task, task_id=..., num_tasks=..., **kwargs) -> gym.Env``.
        observation_dim: size of the observation vector of every task.
        action_dim: size of the action vector of every task.
    """

    name: str
    tasks: tuple[str, ...]
    env_factory: Callable[..., gym.Env]
    observation_dim: int
    action_dim: int

    @property
    def num_tasks(self) -> int:
        return len(self.tasks)

    def task_id(self, task: str) -> int:
        """Index of ``task`` in this suite; raises :class:`EnvError` for an unknown task."""
        try:
            return self.tasks.index(task)
        except ValueError:
            raise EnvError(
                f"suite {self.name}", "task", f"unknown task {task!r}, expected one of {list(self.tasks)}"
            ) from None

    def make_env(self, task: str, **kwargs: Any) -> gym.Env:
        """A fresh Gymnasium env for ``task``; ``kwargs`` go to the suite's env class."""
        return self.env_factory(task, task_id=self.task_id(task), num_tasks=self.num_tasks, **kwargs)

    def one_hot(self, task_id: torch.Tensor) -> torch.Tensor:
        """One-hot float32 encoding of integer task ids (``[...] -> [..., num_tasks]``)."""
        return torch.nn.functional.one_hot(task_id.long(), self.num_tasks).to(torch.float32)


ENV_SETTINGS = ("max_episode_steps", "reward_transform", "benchmark_seed", "configurations")
"""The keys of ``conf/env/<suite>.yaml`` that every env of the suite is built with (where the suite has them)."""


def env_settings(env_cfg: Any) -> dict[str, Any]:
    """The :data:`ENV_SETTINGS` an env config has (``configurations`` is Meta-World's only)."""
    return {key: env_cfg[key] for key in ENV_SETTINGS if key in env_cfg}


_BUILDERS: dict[str, Callable[[], Suite]] = {}


def register_suite(name: str, builder: Callable[[], Suite]) -> None:
    """Register a suite under ``name``; ``builder()`` is called on first use only."""
    _BUILDERS[name] = builder
    get_suite.cache_clear()


def available_suites() -> tuple[str, ...]:
    """Names of the registered suites."""
    return tuple(sorted(_BUILDERS))


@cache
def get_suite(name: str) -> Suite:
    """The suite called ``name``; raises :class:`EnvError` naming the known suites otherwise."""
    if name not in _BUILDERS:
        raise EnvError("env", "name", f"unknown suite {name!r}, expected one of {list(available_suites())}")
    return _BUILDERS[name]()


def _metaworld_suite(name: str, tasks: tuple[str, ...]) -> Suite:
    from srtd_torchrl.envs.metaworld_env import MetaWorldTaskEnv

    return Suite(name=name, tasks=tasks, env_factory=partial(MetaWorldTaskEnv, benchmark=name), observation_dim=39,
                 action_dim=4)


def _mt50_tasks() -> tuple[str, ...]:
    from metaworld.env_dict import MT50_V3

    return tuple(MT50_V3)


def _drone_suite() -> Suite:
    from srtd_torchrl.envs.drone.env import DRONE_TASKS, DroneNavigationEnv

    return Suite(name="drone", tasks=DRONE_TASKS, env_factory=DroneNavigationEnv, observation_dim=28, action_dim=3)


def _drone_airsim_suite() -> Suite:
    from srtd_torchrl.envs.drone.airsim_backend import AirSimDroneEnv
    from srtd_torchrl.envs.drone.env import DRONE_TASKS

    return Suite(name="drone_airsim", tasks=DRONE_TASKS, env_factory=AirSimDroneEnv, observation_dim=28,
                 action_dim=3)


register_suite("mt10", lambda: _metaworld_suite("mt10", MT10_TASKS))
register_suite("drone", _drone_suite)
register_suite("drone_airsim", _drone_airsim_suite)
register_suite("mt50", lambda: _metaworld_suite("mt50", _mt50_tasks()))
