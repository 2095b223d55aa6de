"""Task embeddings as the agent's ``task_context``, identical in training and in evaluation.

Training: every transition ``t`` of the data gets ``z_t = q_theta(tau_t)`` from its own
window (``tau_t`` = the ``n`` transitions before ``t`` and ``s_t``) and, under ``"next"``,
``z_{t+1}`` from the window of ``t + 1`` (the ``n`` transitions up to ``t`` and ``s_{t+1}``).
Past positions before the episode's start are zero and masked.

Evaluation: :class:`RollingWindowContext` keeps the last ``n`` steps of each env, zero and
masked at the start of an episode, and encodes them the same way.

Example:
    >>> from srtd_torchrl.embedding.learner import EmbeddingLearner
    >>> learner = EmbeddingLearner(observation_dim=3, action_dim=2, n=2, sr_weight=0.0)
    >>> EmbeddingConditioning(learner).dim
    4
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from srtd_torchrl.conditioning import Conditioning
from srtd_torchrl.data.samplers import transition_episode_bounds, window_index
from srtd_torchrl.embedding.learner import EmbeddingLearner
from srtd_torchrl.modules.embeddings import TaskEncoder


class EmbeddingConditioning(Conditioning):
    """``task_context = z`` from the frozen task encoder of a trained :class:`EmbeddingLearner`.

    Keyword Args:
        chunk: transitions encoded per forward pass when annotating.
    """

    def __init__(self, learner: EmbeddingLearner, *, chunk: int = 16384) -> None:
        self.learner = learner
        self.encoder: TaskEncoder = learner.task_encoder
        self.encoder.requires_grad_(False)
        self.n, self.dim, self.chunk = learner.n, learner.latent_dim, chunk

    @torch.no_grad()
    def embed(self, data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """``(z_t, z_{t+1})`` ``[N, latent]`` for every transition of ``data`` (episodes contiguous)."""
        start, end = transition_episode_bounds(data)
        obs, act = data.get("observation"), data.get("action")
        reward, next_obs = data.get(("next", "reward")), data.get(("next", "observation"))
        offsets = torch.arange(-self.n, 1)  # t-n .. t
        current, following = [], []
        size = len(start)
        for first in range(0, size, self.chunk):
            centre = torch.arange(first, min(first + self.chunk, size))
            index, mask = window_index(centre, start, end, offsets)
            o, a, r = obs[index], act[index], reward[index]
            current.append(self.encoder(o[:, :-1], a[:, :-1], r[:, :-1], mask[:, :-1], obs[centre]))
            following.append(self.encoder(o[:, 1:], a[:, 1:], r[:, 1:], mask[:, 1:], next_obs[centre]))
        return torch.cat(current), torch.cat(following)

    def contexts(self, data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        return self.embed(data)

    def online(self) -> RollingWindowContext:
        return RollingWindowContext(self.encoder)


class RollingWindowContext:
    """The last ``n`` (s, a, r) of each env and its current ``s``, encoded to ``z`` on demand."""

    def __init__(self, encoder: TaskEncoder) -> None:
        self.encoder = encoder
        self.n = encoder.n

    @classmethod
    def resume(cls, encoder: TaskEncoder, *, observation: torch.Tensor, action: torch.Tensor, reward: torch.Tensor,
               mask: torch.Tensor, current_observation: torch.Tensor) -> RollingWindowContext:
        """A window that goes on from given past steps ``[B, n, ...]`` (``mask`` ``[B, n]``) and current ``s``."""
        window = cls(encoder)
        window.observation, window.action = observation.clone(), action.clone()
        window.reward, window.mask = reward.reshape(*mask.shape, 1).clone(), mask.clone()
        window.current_observation = current_observation.clone()
        return window

    def reset(self, task_ids: torch.Tensor, observation: torch.Tensor) -> None:
        batch = observation.shape[0]
        self.observation = torch.zeros(batch, self.n, self.encoder.observation_dim)
        self.action = torch.zeros(batch, self.n, self.encoder.action_dim)
        self.reward = torch.zeros(batch, self.n, 1)
        self.mask = torch.zeros(batch, self.n, dtype=torch.bool)
        self.current_observation = observation.clone()

    @torch.no_grad()
    def current(self) -> torch.Tensor:
        return self.encoder(self.observation, self.action, self.reward, self.mask, self.current_observation)

    def observe(self, action: torch.Tensor, reward: torch.Tensor, next_observation: torch.Tensor) -> None:
        self.observation = _push(self.observation, self.current_observation)
        self.action = _push(self.action, action)
        self.reward = _push(self.reward, reward.reshape(-1, 1))
        self.mask = _push(self.mask, torch.ones(len(self.mask), dtype=torch.bool))
        self.current_observation = next_observation.clone()


def _push(history: torch.Tensor, newest: torch.Tensor) -> torch.Tensor:
    """Drop the oldest step of ``[B, n, ...]`` and append ``newest`` ``[B, ...]``."""
    return torch.cat([history[:, 1:], newest.unsqueeze(1)], dim=1)
