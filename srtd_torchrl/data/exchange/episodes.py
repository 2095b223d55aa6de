"""Episode views shared by the exporters and importers.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> data = TensorDict({"episode": torch.tensor([0, 0, 1])}, [3])
    >>> [e.batch_size[0] for e in split_episodes(data)]
    [2, 1]
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from srtd_torchrl.data.samplers import episode_bounds


def split_episodes(data: TensorDictBase, *, key: str = "episode") -> list[TensorDictBase]:
    """The episodes of a flat dataset (episodes stored contiguously), in order."""
    start, end = episode_bounds(data.get(key))
    firsts = (start == torch.arange(len(start))).nonzero().squeeze(-1).tolist()
    return [data[s: int(end[s]) + 1] for s in firsts]
