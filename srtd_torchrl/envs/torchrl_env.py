"""TorchRL views of the suite envs: one task as a ``GymWrapper``, a whole suite as a ``SerialEnv``.

Besides TorchRL's usual keys (``observation``, ``("next", "reward")``, ``done``/``terminated``/
``truncated``), the wrapped env reads three info entries as scalar keys: ``success`` (bool),
``raw_reward`` (float32, the untransformed reward; 0 at reset) and ``task_id`` (int64).

Example:
    >>> env = make_torchrl_env("mt10", "reach-v3", max_episode_steps=5)
    >>> rollout = env.rollout(5)
    >>> rollout["next", "success"].shape, rollout["next", "truncated"][-1].item()
    (torch.Size([5]), True)
    >>> suite_env = make_suite_env("mt10", tasks=["reach-v3", "push-v3"], max_episode_steps=5)
    >>> suite_env.rollout(5).batch_size
    torch.Size([2, 5])
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import torch
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import GymWrapper, SerialEnv
from torchrl.envs.libs.gym import default_info_dict_reader

from srtd_torchrl.envs.suites import Suite, get_suite

INFO_KEYS = ("success", "raw_reward", "task_id")


def _info_spec() -> Composite:
    return Composite(
        success=Categorical(2, shape=(), dtype=torch.bool),
        raw_reward=Unbounded(shape=(), dtype=torch.float32),
        task_id=Unbounded(shape=(), dtype=torch.int64),
    )


def _resolve(suite: str | Suite) -> Suite:
    return get_suite(suite) if isinstance(suite, str) else suite


def make_torchrl_env(suite: str | Suite, task: str, *, device: str = "cpu", **env_kwargs: Any) -> GymWrapper:
    """Wrap the Gymnasium env of ``task`` in ``suite`` as a TorchRL env.

    Args:
        suite: a suite name (``"mt10"``) or a :class:`Suite`.
        task: task name inside the suite.

    Keyword Args:
        device: device of the output tensordicts.
        **env_kwargs: forwarded to the suite's env class (``max_episode_steps``, ``reward_transform``...).
    """
    env = GymWrapper(_resolve(suite).make_env(task, **env_kwargs), device=device)
    env.set_info_dict_reader(default_info_dict_reader(list(INFO_KEYS), spec=_info_spec()))
    return env


def make_suite_env(
    suite: str | Suite,
    *,
    tasks: Sequence[str] | None = None,
    device: str = "cpu",
    **env_kwargs: Any,
) -> SerialEnv:
    """All tasks of ``suite`` (or the listed ``tasks``) stepped together, one sub-env per task.

    The batch dimension follows the task order given (default: the suite's order).
    """
    resolved = _resolve(suite)
    names = list(resolved.tasks if tasks is None else tasks)

    def factory(task: str) -> Callable[[], GymWrapper]:
        return lambda: make_torchrl_env(resolved, task, device=device, **env_kwargs)

    return SerialEnv(len(names), [factory(task) for task in names], device=device)
