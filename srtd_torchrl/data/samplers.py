"""Sub-trajectory window sampling that never crosses an episode boundary.

A window around transition ``t`` covers ``t - past .. t + future - 1`` (``past + future``
positions; ``t`` itself at position ``past``). That is the skill encoder's 2n-step
``(s, a)_{t-n..t+n-1}`` with ``past = future = n``, and it contains the task encoder's n-step
past of both ``t`` and ``t + 1``.

Rule at episode edges: a position outside ``t``'s episode reads the episode's nearest
in-episode transition (its index is clamped to the episode) and is marked ``False`` in the
sample's ``window_mask``. Consumers must treat masked positions as absent (the encoders zero
them, as the evaluation-time rolling window does before an episode has ``n`` past steps).
So every transition can be a window centre, and no window reads another episode.

Example:
    >>> import torch
    >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
    >>> from tensordict import TensorDict
    >>> episode = torch.tensor([0, 0, 0, 1, 1])
    >>> start, end = episode_bounds(episode)
    >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(5), batch_size=4,
    ...     sampler=WindowSampler(start, end, past=2, future=2), generator=torch.Generator().manual_seed(0))
    >>> _ = rb.extend(TensorDict({"episode": episode}, batch_size=[5]))
    >>> batch = rb.sample()
    >>> batch.shape, bool((batch["episode"] == batch["episode"][:, 2:3]).all())
    (torch.Size([4, 4]), True)
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data.replay_buffers.samplers import Sampler
from torchrl.data.replay_buffers.storages import Storage

WINDOW_MASK = "window_mask"
GLOBAL_EPISODE_KEY = "global_episode"  # a mix's episode ids, unique across its datasets (data/mix_data.py)


def episode_bounds(episode: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """First and last storage index of each transition's episode (episodes stored contiguously)."""
    _, inverse, counts = torch.unique_consecutive(episode, return_inverse=True, return_counts=True)
    ends = torch.cumsum(counts, 0) - 1
    starts = ends - counts + 1
    return starts[inverse], ends[inverse]


def episode_ids(data: TensorDictBase) -> torch.Tensor:
    """Each transition's episode: the mix's ``global_episode`` where present (episodes numbered across
    datasets), else the dataset's own ``episode``."""
    return data.get(GLOBAL_EPISODE_KEY) if GLOBAL_EPISODE_KEY in data.keys() else data.get("episode")


def transition_episode_bounds(data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`episode_bounds` of :func:`episode_ids`: first and last index of each transition's episode."""
    return episode_bounds(episode_ids(data))


def window_index(
    centre: torch.Tensor, episode_start: torch.Tensor, episode_end: torch.Tensor, offsets: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Storage indices ``[B, W]`` of the windows ``centre + offsets``, clamped to each centre's
    episode, and the mask of the positions that are really inside it (the rule above)."""
    index = centre.unsqueeze(-1) + offsets
    start = episode_start[centre].unsqueeze(-1)
    end = episode_end[centre].unsqueeze(-1)
    mask = (index >= start) & (index <= end)
    return torch.maximum(torch.minimum(index, end), start), mask


class WindowSampler(Sampler):
    """Uniform window centres; returns ``[B, past + future]`` indices and a ``window_mask``.

    Args:
        episode_start: ``[N]`` first storage index of each transition's episode.
        episode_end: ``[N]`` last storage index of each transition's episode.

    Keyword Args:
        past: positions before the centre (the paper's n; default 4).
        future: positions from the centre on, the centre included (default 4).
    """

    def __init__(
        self, episode_start: torch.Tensor, episode_end: torch.Tensor, *, past: int = 4, future: int = 4
    ) -> None:
        if past < 0 or future < 1:
            raise ValueError(f"expected past >= 0 and future >= 1, got past={past}, future={future}")
        self.episode_start = episode_start.long()
        self.episode_end = episode_end.long()
        self.past = past
        self.future = future
        self._offsets = torch.arange(-past, future)

    def sample(self, storage: Storage, batch_size: int) -> tuple[torch.Tensor, dict[str, Any]]:
        if len(storage) != len(self.episode_start):
            raise RuntimeError(
                f"WindowSampler built for {len(self.episode_start)} transitions, storage holds {len(storage)}"
            )
        centre = torch.randint(0, len(storage), (batch_size,), generator=self._rng)
        index, mask = window_index(centre, self.episode_start, self.episode_end, self._offsets)
        return index, {WINDOW_MASK: mask}

    def _empty(self) -> None:
        pass

    def dumps(self, path: Any) -> None:
        # Stateless apart from the episode bounds, which are rebuilt from the data.
        pass

    def loads(self, path: Any) -> None:
        pass

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        pass
