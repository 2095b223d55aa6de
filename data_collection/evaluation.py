"""Measure a behaviour policy: success rate and mean return over a task's configurations."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym

from data_collection.episodes import Policy, record_episode
from srtd_torchrl.envs.metaworld_env import NUM_CONFIGURATIONS


@dataclass(frozen=True)
class PolicyScore:
    """Evaluation of one policy.

    Args:
        success_rate: fraction of episodes successful at their last step (the paper's tables).
        success_any: fraction successful at any step (Meta-World's definition).
        mean_return: mean undiscounted return of the training reward.
        episodes: how many episodes were run.
    """

    success_rate: float
    success_any: float
    mean_return: float
    episodes: int


def evaluate_policy(env: gym.Env, policy: Policy, *, episodes: int) -> PolicyScore:
    """Run ``episodes`` episodes on configurations ``0, 1, ...`` (cycling the 50) and score them."""
    last, any_step, returns = 0, 0, 0.0
    for k in range(episodes):
        episode = record_episode(env, policy, behavior_id=0, options={"config_index": k % NUM_CONFIGURATIONS})
        success = episode["next", "success"].squeeze(-1)
        last += int(success[-1])
        any_step += int(success.any())
        returns += float(episode["next", "reward"].sum())
    return PolicyScore(last / episodes, any_step / episodes, returns / episodes, episodes)
