"""Evaluate a policy on every task of a suite, the way the paper reports it.

Per task, ``episodes_per_task`` episodes on configurations ``0, 1, 2, ...`` (cycling the 50;
the paper runs all 50), with deterministic actions. All tasks are stepped together: one env
per task, one batched policy call per step. Success is counted both ways: at the episode's
last step (the paper's tables) and at any step (Meta-World's own definition).

Example:
    >>> import torch
    >>> from tensordict.nn import TensorDictModule
    >>> from srtd_torchrl.conditioning import OneHotConditioning
    >>> zero = TensorDictModule(lambda obs, ctx: torch.zeros(obs.shape[0], 4),
    ...                         in_keys=["observation", "task_context"], out_keys=["action"])
    >>> evaluator = SuiteEvaluator("mt10", tasks=["reach-v3", "push-v3"], episodes_per_task=1,
    ...                            env_kwargs={"max_episode_steps": 10})
    >>> result = evaluator.evaluate(zero, OneHotConditioning(num_tasks=10).online())
    >>> [t.task for t in result.tasks], result.mean_success_last
    (['reach-v3', 'push-v3'], 0.0)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from srtd_torchrl.conditioning import TaskContext
from srtd_torchrl.device import module_device
from srtd_torchrl.envs.metaworld_env import NUM_CONFIGURATIONS
from srtd_torchrl.envs.suites import Suite, get_suite
from srtd_torchrl.modules import TASK_CONTEXT
from srtd_torchrl.threads import torch_threads

PROGRESS_DELAY_S = 5.0  # a bar shows only once building the envs or evaluating has taken this long


@dataclass(frozen=True)
class TaskScore:
    """One task's evaluation: success at the last step, at any step, and mean return."""

    task: str
    episodes: int
    success_last: float
    success_any: float
    mean_return: float


@dataclass(frozen=True)
class EvaluationResult:
    """Per-task scores and their means over tasks."""

    tasks: tuple[TaskScore, ...]

    @property
    def mean_success_last(self) -> float:
        return float(np.mean([t.success_last for t in self.tasks]))

    @property
    def mean_success_any(self) -> float:
        return float(np.mean([t.success_any for t in self.tasks]))

    @property
    def mean_return(self) -> float:
        return float(np.mean([t.mean_return for t in self.tasks]))

    def as_dict(self) -> dict[str, Any]:
        return {
            "per_task": {t.task: asdict(t) for t in self.tasks},
            "mean_success_last": self.mean_success_last,
            "mean_success_any": self.mean_success_any,
            "mean_return": self.mean_return,
        }

    def format_table(self) -> str:
        lines = [f"{'task':<28} {'success@last':>12} {'success@any':>12} {'return':>9}"]
        for t in self.tasks:
            lines.append(f"{t.task:<28} {100 * t.success_last:>11.1f}% {100 * t.success_any:>11.1f}% "
                         f"{t.mean_return:>9.3f}")
        lines.append(f"{'mean':<28} {100 * self.mean_success_last:>11.1f}% {100 * self.mean_success_any:>11.1f}% "
                     f"{self.mean_return:>9.3f}")
        return "\n".join(lines)


class SuiteEvaluator:
    """Runs a policy on the tasks of a suite, all tasks stepped together.

    Args:
        suite: suite name or :class:`Suite`.

    Keyword Args:
        tasks: the tasks to evaluate (default: all of the suite).
        episodes_per_task: episodes per task, on configurations 0, 1, ... (paper: 50).
        env_kwargs: forwarded to the suite's envs (``max_episode_steps``, ``reward_transform``...).
        seed: seed of the envs' own randomness.
        progress: show a bar (episodes, rate, ETA) when building the envs or evaluating takes longer
            than a few seconds, as an MT50 evaluator or a paper-scale evaluation does.
        threads: PyTorch's threads while it evaluates (default 1). A step's policy call has a row per task,
            too few to share out, and on several OpenMP threads that sleep between ops each op may wake
            one: MT10's evaluation of a 3x256 actor ran 1.13x faster on one thread than on two (median of 8
            alternate rounds, ``benchmarks/env_steps.py``) on the 2-core Zen 4 VM of ``benchmarks/README.md``.
    """

    def __init__(self, suite: str | Suite, *, tasks: Sequence[str] | None = None, episodes_per_task: int = 50,
                 env_kwargs: dict[str, Any] | None = None, seed: int = 0, progress: bool = False,
                 threads: int = 1) -> None:
        self.suite = get_suite(suite) if isinstance(suite, str) else suite
        self.tasks = list(self.suite.tasks if tasks is None else tasks)
        self.episodes_per_task = episodes_per_task
        self.progress = progress
        self.envs = [self.suite.make_env(task, **(env_kwargs or {}))
                     for task in self._bar(self.tasks, f"{self.suite.name} envs", "env")]
        self.task_ids = torch.tensor([self.suite.task_id(t) for t in self.tasks])
        self.seed = seed
        self.threads = threads

    @torch.no_grad()
    def evaluate(self, policy: TensorDictModuleBase, context: TaskContext) -> EvaluationResult:
        """Score ``policy``, conditioned by ``context``, on every task.

        The envs and ``context`` run on the CPU; each step's inputs go to the policy's device and its
        actions come back.
        """
        device = module_device(policy)
        n = len(self.envs)
        last = np.zeros(n)
        anywhere = np.zeros(n)
        returns = np.zeros(n)
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch_threads(self.threads):
            for episode in self._bar(range(self.episodes_per_task), f"eval {self.suite.name}", "episode"):
                options = {"config_index": episode % NUM_CONFIGURATIONS}
                obs = torch.as_tensor(np.stack([env.reset(seed=self.seed + episode, options=options)[0]
                                                for env in self.envs]))
                context.reset(self.task_ids, obs)
                active = np.ones(n, dtype=bool)
                succeeded = np.zeros(n, dtype=bool)
                success_now = np.zeros(n, dtype=bool)
                while active.any():
                    td = TensorDict({"observation": obs, TASK_CONTEXT: context.current()}, batch_size=[n])
                    action = policy(td.to(device)).get("action").clamp(-1.0, 1.0).cpu()
                    rewards = torch.zeros(n, 1)
                    next_obs = obs.clone()
                    for i in np.flatnonzero(active):
                        o, r, terminated, truncated, info = self.envs[i].step(action[i].numpy())
                        next_obs[i] = torch.as_tensor(o)
                        rewards[i] = r
                        returns[i] += r
                        success_now[i] = bool(info["success"])
                        succeeded[i] |= success_now[i]
                        if terminated or truncated:
                            active[i] = False
                            last[i] += success_now[i]
                    context.observe(action, rewards, next_obs)
                    obs = next_obs
                anywhere += succeeded
        k = self.episodes_per_task
        return EvaluationResult(tuple(
            TaskScore(task, k, last[i] / k, anywhere[i] / k, returns[i] / k) for i, task in enumerate(self.tasks)
        ))

    def _bar(self, items: Sequence, description: str, unit: str) -> tqdm:
        return tqdm(items, desc=description, unit=unit, leave=False, delay=PROGRESS_DELAY_S,
                    disable=not self.progress, dynamic_ncols=True)

    def close(self) -> None:
        for env in self.envs:
            env.close()
