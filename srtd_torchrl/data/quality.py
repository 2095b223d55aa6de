"""Per-transition quality estimates R(s, a) used by skill regularization.

The authors' code weights each sample by the discounted return of the episode it comes from
(``shared/paper/README.md``); :func:`episode_discounted_return` computes it for a flat
dataset where ``episode`` ids are contiguous blocks.

Example:
    >>> import torch
    >>> reward = torch.tensor([1.0, 1.0, 2.0])
    >>> episode = torch.tensor([0, 0, 1])
    >>> step = torch.tensor([0, 1, 0])
    >>> episode_discounted_return(reward, episode, step, gamma=0.5)
    tensor([1.5000, 1.5000, 2.0000])
"""

from __future__ import annotations

import torch


def episode_discounted_return(
    reward: torch.Tensor, episode: torch.Tensor, step_count: torch.Tensor, *, gamma: float = 0.99
) -> torch.Tensor:
    """``sum_t gamma^t r_t`` over each transition's episode, repeated for its transitions.

    Args:
        reward: ``[N]`` rewards.
        episode: ``[N]`` episode ids; each episode's transitions stored together.
        step_count: ``[N]`` step index inside the episode.
        gamma: discount (0.99 in the authors' code).
    """
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    _, inverse = torch.unique_consecutive(episode, return_inverse=True)
    discounted = reward.double() * torch.pow(torch.tensor(gamma, dtype=torch.float64), step_count.double())
    totals = torch.zeros(int(inverse.max()) + 1, dtype=torch.float64).index_add_(0, inverse, discounted)
    return totals[inverse].to(reward.dtype)


def discounted_return_to_go(
    reward: torch.Tensor, episode: torch.Tensor, *, gamma: float = 0.99
) -> torch.Tensor:
    """``sum_{k >= t} gamma^(k - t) r_k`` inside each transition's episode (episodes contiguous).

    Example:
        >>> discounted_return_to_go(torch.tensor([1.0, 1.0, 2.0]), torch.tensor([0, 0, 1]), gamma=0.5)
        tensor([1.5000, 1.0000, 2.0000])
    """
    out = torch.empty_like(reward, dtype=torch.float64)
    running = 0.0
    last_episode = None
    for i in range(len(reward) - 1, -1, -1):
        if episode[i] != last_episode:
            running, last_episode = 0.0, episode[i]
        running = float(reward[i]) + gamma * running
        out[i] = running
    return out.to(reward.dtype)
