"""One Meta-World task as a Gymnasium env with the paper's episode and reward conventions.

Conventions (appendix A.1 and the authors' code, see ``shared/paper/README.md``):

* Each task has 50 fixed object/goal configurations: ``metaworld.MT1(task, seed=benchmark_seed)``.
  They depend only on the task and ``benchmark_seed`` (default 0), so a task has the same
  configurations in the MT10 and the MT50 suite; drawn once, they are kept on disk
  (:mod:`.metaworld_configurations`).
* Episode ``e`` after ``reset(seed=s)`` uses configuration ``order_s[e % 50]``, where ``order_s``
  is a permutation of the 50 drawn from ``numpy.random.default_rng(s)``: every configuration is
  visited once per 50 episodes, in an order fixed by the seed. ``reset(options={"config_index": k})``
  forces configuration ``k`` (evaluation sweeps all 50 this way);
  ``reset(options={"episode_index": e})`` continues the cycle at episode ``e`` (a resumed
  collector uses it to pick up where the killed one stopped).
* Episodes are truncated after ``max_episode_steps`` (default 200, as the authors' code; Meta-World's
  own limit is 500). Meta-World has no terminal states, so ``terminated`` is always False.
* The reward is transformed (``raw``, ``scaled`` or ``relative``; see :mod:`.rewards`); the raw
  reward is in ``info["raw_reward"]``, Meta-World's success flag in ``info["success"]``.

Example:
    >>> env = MetaWorldTaskEnv("reach-v3", task_id=0, num_tasks=10)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, int(info["task_id"])
    ((39,), 0)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from srtd_torchrl.envs.metaworld_configurations import CONFIGURATIONS, NUM_CONFIGURATIONS, task_configurations
from srtd_torchrl.envs.metaworld_models import new_metaworld_env
from srtd_torchrl.envs.rewards import make_reward_transform
from srtd_torchrl.errors import EnvError

DEFAULT_MAX_EPISODE_STEPS = 200  # authors' code; Meta-World's own limit is 500
METAWORLD_PATH_LIMIT = 500


def configuration_order(seed: int) -> np.ndarray:
    """The order in which episodes visit the 50 configurations after ``reset(seed=seed)``."""
    return np.random.default_rng(seed).permutation(NUM_CONFIGURATIONS)


class MetaWorldTaskEnv(gym.Env):
    """A Meta-World ``-v3`` task with fixed configurations, a step limit and a reward transform.

    Args:
        task: Meta-World task name, e.g. ``"reach-v3"``.

    Keyword Args:
        task_id: index of the task in its suite's task list.
        num_tasks: number of tasks in the suite (size of the one-hot).
        max_episode_steps: steps after which an episode is truncated.
        reward_transform: ``"raw"``, ``"scaled"`` or ``"relative"`` (paper default).
        benchmark_seed: seed of the 50 configurations (not of the episodes).
        configurations: ``"mt1"``, the task's own draw, or ``"benchmark"``, the configurations of the
            suite's Meta-World benchmark (``benchmark``: ``"mt10"`` or ``"mt50"``, set by the suite).
        benchmark: the suite's benchmark.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        task: str,
        *,
        task_id: int,
        num_tasks: int,
        max_episode_steps: int = DEFAULT_MAX_EPISODE_STEPS,
        reward_transform: str = "relative",
        benchmark_seed: int = 0,
        configurations: str = "mt1",
        benchmark: str = "mt10",
    ) -> None:
        if not 0 <= task_id < num_tasks:
            raise EnvError(task, "task_id", f"got {task_id}, expected 0 <= task_id < {num_tasks}")
        if max_episode_steps < 1:
            raise EnvError(task, "max_episode_steps", f"got {max_episode_steps}, expected >= 1")
        self.task = task
        self.task_id = task_id
        self.num_tasks = num_tasks
        self.max_episode_steps = max_episode_steps
        self.reward_transform = make_reward_transform(reward_transform)
        if configurations not in CONFIGURATIONS:
            raise EnvError(task, "configurations", f"got {configurations!r}, expected one of {CONFIGURATIONS}")
        self.configurations = task_configurations(task, benchmark_seed,
                                                  "mt1" if configurations == "mt1" else benchmark)

        self._inner = new_metaworld_env(task)
        self._inner.max_path_length = max(METAWORLD_PATH_LIMIT, max_episode_steps)
        self._inner.set_task(self.configurations[0])
        self._config_index = 0

        obs_dim = self._inner.observation_space.shape[0]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, self._inner.action_space.shape, np.float32)
        self._order = configuration_order(0)
        self._episode = 0
        self._t = 0

    @property
    def task_one_hot(self) -> np.ndarray:
        """The task's one-hot vector over the suite, float32 ``[num_tasks]``."""
        return np.eye(self.num_tasks, dtype=np.float32)[self.task_id]

    @property
    def metaworld_env(self) -> Any:
        """The wrapped Meta-World env (its MuJoCo ``model`` and ``data``, ``evaluate_state``)."""
        return self._inner

    @property
    def config_index(self) -> int:
        """The configuration of the current episode."""
        return self._config_index

    @property
    def episode_index(self) -> int:
        """How many episodes have started since the last seeded reset."""
        return self._episode

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self._order = configuration_order(seed)
            self._episode = 0
            self.action_space.seed(seed)
        options = options or {}
        if "episode_index" in options:
            self._episode = int(options["episode_index"])
        if "config_index" in options:
            index = int(options["config_index"])
            if not 0 <= index < NUM_CONFIGURATIONS:
                raise EnvError(self.task, "config_index", f"got {index}, expected 0..49")
        else:
            index = int(self._order[self._episode % NUM_CONFIGURATIONS])
        self._episode += 1
        if index != self._config_index:
            self._inner.set_task(self.configurations[index])
            self._config_index = index
        obs, _ = self._inner.reset(seed=seed)
        self._t = 0
        self.reward_transform.reset()
        return obs.astype(np.float32), self._info(raw_reward=0.0, success=False)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, raw_reward, _, _, inner_info = self._inner.step(np.asarray(action, dtype=np.float32))
        self._t += 1
        info = self._info(raw_reward=raw_reward, success=inner_info["success"])
        reward = self.reward_transform(raw_reward)
        truncated = self._t >= self.max_episode_steps
        return obs.astype(np.float32), reward, False, truncated, info

    def _info(self, *, raw_reward: float, success: bool) -> dict[str, np.generic]:
        # Same keys at reset and step, as numpy scalars, so info readers (TorchRL's
        # GymWrapper) see one schema; at reset there is no reward yet and no success.
        return {
            "raw_reward": np.float32(raw_reward),
            "success": np.bool_(success),
            "task_id": np.int64(self.task_id),
            "config_index": np.int64(self._config_index),
        }

    def close(self) -> None:
        self._inner.close()
