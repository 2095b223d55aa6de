"""CDS's task rewards: every transition's reward under every task of its suite, ``("next", "task_rewards")``.

The stage replays every episode of the mix under each task's Meta-World reward
(:func:`~srtd_torchrl.data.task_rewards.task_rewards`). Its artifact is a cache per dataset, inside
the dataset's own folder, so every seed and rerun of any method on that dataset pays for it once.

Example:
    >>> TaskRewards().conditionings
    ('one_hot',)
"""

from __future__ import annotations

from pathlib import Path

from srtd_torchrl.data.task_rewards import TASK_REWARDS_KEY, task_rewards
from srtd_torchrl.stages.base import Stage, StageContext


class TaskRewards(Stage):
    """Add ``("next", "task_rewards")`` ``[N, num_tasks]`` to the mix (Meta-World suites only).

    Relabelled transitions take the one-hot context of their new task, so the method conditions on ``one_hot``.
    """

    provides = frozenset({"task_rewards"})
    conditionings = ("one_hot",)

    def run(self, context: StageContext, folder: Path) -> None:
        env = context.env
        context.mix.data.set(TASK_REWARDS_KEY, task_rewards(
            context.mix, benchmark_seed=int(env.benchmark_seed),
            configurations=str(env.get("configurations", "mt1")), progress=context.progress))
