"""Gymnasium ids for every task of every suite: ``srtd/<suite>-<task>``, e.g. ``srtd/mt10-reach-v3``.

Each id's entry point builds the task through its suite, so ``gym.make`` gives the env the
package collects and evaluates on (the reward transform, step limit and configurations seed
as keyword arguments). :func:`env_spec` is what the Minari export records, so that
``minari.recover_environment`` rebuilds a task's env from the dataset alone; the spec names its
entry point, so that needs no registration. :func:`register_gymnasium_ids` registers the ids
for ``gym.make("srtd/...")`` by name.

Example:
    >>> spec = env_spec("mt10", "reach-v3", max_episode_steps=200, reward_transform="relative", benchmark_seed=0)
    >>> spec.id, spec.kwargs["task"]
    ('srtd/mt10-reach-v3', 'reach-v3')
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec

from srtd_torchrl.envs.suites import available_suites, get_suite

ENTRY_POINT = "srtd_torchrl.envs.gymnasium_ids:make_task_env"
NAMESPACE = "srtd"


def env_id(suite: str, task: str) -> str:
    """``srtd/<suite>-<task>``."""
    return f"{NAMESPACE}/{suite}-{task}"


def make_task_env(*, suite: str, task: str, **kwargs: Any) -> gym.Env:
    """The entry point of every id: ``get_suite(suite).make_env(task, **kwargs)``."""
    return get_suite(suite).make_env(task, **kwargs)


def env_spec(suite: str, task: str, **kwargs: Any) -> EnvSpec:
    """The spec of ``task``'s env with ``kwargs`` (``max_episode_steps``, ``reward_transform``, ``benchmark_seed``).

    The env enforces its own step limit (and reports truncation itself), so the spec adds no
    ``TimeLimit`` of Gymnasium's.
    """
    get_suite(suite).task_id(task)  # an unknown task fails here, not when the spec is used
    return EnvSpec(id=env_id(suite, task), entry_point=ENTRY_POINT, kwargs={"suite": suite, "task": task, **kwargs},
                   disable_env_checker=True)


def register_gymnasium_ids(suites: tuple[str, ...] | None = None) -> list[str]:
    """Register ``srtd/<suite>-<task>`` for every task of ``suites`` (default: all); returns the ids."""
    ids = []
    for name in suites or available_suites():
        for task in get_suite(name).tasks:
            ids.append(env_id(name, task))
            if ids[-1] not in gym.registry:
                gym.register(id=ids[-1], entry_point=ENTRY_POINT, kwargs={"suite": name, "task": task},
                             disable_env_checker=True)
    return ids
