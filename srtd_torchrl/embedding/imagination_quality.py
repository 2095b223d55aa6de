"""How close SRTD+ID's decoders come to the real transitions they imagine from.

An imagined transition is only as good as the decoders behind it: ``a~ = p_phi(s, z)`` reads the
task embedding ``z`` where the skill decoder was trained on skills ``b``, so it needs skill
regularization to have pulled ``z`` onto ``b``; ``(s~', r~) = p_theta(s, a~, z)`` needs a trained
task decoder. :func:`imagination_quality` scores both on real transitions (where the true ``a``,
``s'`` and ``r`` are known) against baselines that need no training at all:

* actions: ``p_phi(s, z)`` and ``p_phi(s, b)`` (the skill decoder on the transition's own skill)
  against each task's mean action;
* next observations: ``p_theta(s, a, z)`` against "nothing moves" (``s' = s``);
* rewards: ``p_theta``'s reward against each task's mean reward;
* and how far ``z`` lies from the transition's own skill ``b`` (``||z - b||^2``) against the skill
  of another transition drawn at random (what an unaligned ``z`` scores).

A decoder that does no better than its baseline adds noise rather than demonstrations;
:meth:`ImaginationQuality.problems` names each one (``srtd-train`` warns with them and writes
the scores to ``results.json``).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from srtd_torchrl.embedding.learner import EmbeddingLearner
    >>> learner = EmbeddingLearner(observation_dim=3, action_dim=2, n=2, skill_hidden=(8,), task_hidden=(8,))
    >>> n = 10
    >>> data = TensorDict({"observation": torch.randn(n, 3), "action": torch.rand(n, 2) * 2 - 1,
    ...     "task_context": torch.randn(n, 4), "task_id": torch.zeros(n, dtype=torch.int64),
    ...     "episode": torch.zeros(n, dtype=torch.int64),
    ...     "next": {"observation": torch.randn(n, 3), "reward": torch.randn(n, 1)}}, [n])
    >>> quality = imagination_quality(data, learner)
    >>> sorted(quality.as_dict())[:3]
    ['action_mse', 'action_mse_own_skill', 'action_mse_task_mean']
"""

from __future__ import annotations

import dataclasses
import warnings

import torch
from tensordict import TensorDictBase

from srtd_torchrl.data.samplers import transition_episode_bounds, window_index
from srtd_torchrl.embedding.learner import EmbeddingLearner
from srtd_torchrl.modules import TASK_CONTEXT


class ImaginationQualityWarning(UserWarning):
    """An SRTD+ID decoder does no better than a baseline that needs no training."""


@dataclasses.dataclass(frozen=True)
class ImaginationQuality:
    """Mean squared errors of the decoders on real transitions, beside their baselines."""

    action_mse: float
    action_mse_own_skill: float
    action_mse_task_mean: float
    next_observation_mse: float
    next_observation_mse_unchanged: float
    reward_mse: float
    reward_mse_task_mean: float
    skill_gap: float
    skill_gap_shuffled: float
    transitions: int

    def as_dict(self) -> dict[str, float | int]:
        return dataclasses.asdict(self)

    def problems(self) -> list[str]:
        """One sentence per decoder output that is no better than its baseline."""
        found = []
        if self.action_mse >= self.action_mse_task_mean:
            cause = ("but on each transition's own skill b it scores {:.4g}: z is not aligned with b"
                     if self.action_mse_own_skill < self.action_mse_task_mean else
                     "and on each transition's own skill b it scores {:.4g}: the skill decoder is undertrained")
            found.append(f"imagined actions p_phi(s, z) are further from the data's actions (MSE "
                         f"{self.action_mse:.4g}) than each task's mean action ({self.action_mse_task_mean:.4g}), "
                         + cause.format(self.action_mse_own_skill))
        if self.next_observation_mse >= self.next_observation_mse_unchanged:
            found.append(f"imagined next observations are further from the real ones (MSE "
                         f"{self.next_observation_mse:.4g}) than the unchanged observation "
                         f"({self.next_observation_mse_unchanged:.4g})")
        if self.reward_mse >= self.reward_mse_task_mean:
            found.append(f"imagined rewards are further from the real ones (MSE {self.reward_mse:.4g}) than "
                         f"each task's mean reward ({self.reward_mse_task_mean:.4g})")
        return found


def warn_of_poor_imagination(quality: ImaginationQuality, *, embedding_epochs: int, sr_weight: float) -> None:
    """One :class:`ImaginationQualityWarning` per decoder output no better than its baseline.

    The knobs it names: the embedding stage's length, and L_SR's weight, which is all that pulls
    ``z`` onto ``b`` (L_SR = ``sr_weight * R * ||z - b||^2``, and the episode return ``R`` stays
    below about 1 on relative rewards).
    """
    for problem in quality.problems():
        warnings.warn(f"SRTD+ID: {problem}. Imagined demonstrations built on this add noise; the embedding "
                      f"stage ran scale.embedding.epochs={embedding_epochs} (the paper: 300) with "
                      f"method.stages.embedding.sr_weight={sr_weight:g}", ImaginationQualityWarning, stacklevel=2)


@torch.no_grad()
def imagination_quality(data: TensorDictBase, learner: EmbeddingLearner, *, transitions: int = 20_000,
                        seed: int = 0) -> ImaginationQuality:
    """Score ``learner``'s decoders on up to ``transitions`` real transitions of the annotated ``data``."""
    size = data.batch_size[0]
    gen = torch.Generator().manual_seed(seed)
    rows = torch.randperm(size, generator=gen)[:transitions]
    start, end = transition_episode_bounds(data)
    window, mask = window_index(rows, start, end, torch.arange(-learner.n, learner.n))
    observation_all, action_all = data.get("observation"), data.get("action")
    observation, action, latent = observation_all[rows], action_all[rows], data.get(TASK_CONTEXT)[rows]
    next_observation, reward = data.get(("next", "observation"))[rows], data.get(("next", "reward"))[rows]
    skill = learner.skill_encoder(observation_all[window], action_all[window], mask)
    predicted_observation, predicted_reward = learner.task_decoder(observation, action, latent)
    task = data.get("task_id")[rows]
    return ImaginationQuality(
        action_mse=_mse(learner.skill_decoder(observation, latent), action),
        action_mse_own_skill=_mse(learner.skill_decoder(observation, skill), action),
        action_mse_task_mean=_mse(_task_means(action, task), action),
        next_observation_mse=_mse(predicted_observation, next_observation),
        next_observation_mse_unchanged=_mse(observation, next_observation),
        reward_mse=_mse(predicted_reward, reward),
        reward_mse_task_mean=_mse(_task_means(reward, task), reward),
        skill_gap=float((latent - skill).pow(2).sum(-1).mean()),
        skill_gap_shuffled=float((latent - skill[torch.randperm(len(rows), generator=gen)]).pow(2).sum(-1).mean()),
        transitions=int(rows.numel()),
    )


def _task_means(values: torch.Tensor, task: torch.Tensor) -> torch.Tensor:
    """Each row replaced by the mean of its task's rows."""
    tasks, inverse = task.unique(return_inverse=True)
    sums = torch.zeros(len(tasks), values.shape[-1]).index_add_(0, inverse, values)
    return (sums / torch.bincount(inverse).unsqueeze(-1))[inverse]


def _mse(prediction: torch.Tensor, target: torch.Tensor) -> float:
    return float((prediction - target).pow(2).mean())
