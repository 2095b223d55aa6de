"""A memmap storage whose batches come from one gather per dtype instead of one per key.

TorchRL's ``LazyMemmapStorage`` answers ``get(index)`` by indexing every leaf of its memmap
TensorDict: a dozen gathers of a few hundred kilobytes for a transition batch, each with its
own overhead. :class:`PackedMemmapStorage` keeps the memmap as the storage of record and, on
the first read after a write, packs its leaves into one contiguous in-memory ``[N, columns]``
tensor per dtype. A batch is then one gather per dtype (an ``index_select``: indexing with a tensor
took four times as long, 163 us against 40 for 1280 rows of 150 floats on one thread of a Zen 4 EPYC),
and its keys are column views of the gathered rows: the same keys, shapes, dtypes and values as the
memmap would give, for any index shape (``[B]`` transitions, ``[B, T]`` windows).

It holds a packed copy of the data in memory beside the memmap (about the size of the data).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> storage = PackedMemmapStorage(4)
    >>> storage.set(torch.arange(4), TensorDict({"a": torch.arange(8.0).view(4, 2),
    ...     "next": {"done": torch.tensor([[False], [False], [False], [True]])}}, [4]))
    >>> batch = storage.get(torch.tensor([3, 0]))
    >>> batch["a"].tolist(), batch["next", "done"].flatten().tolist()
    ([[6.0, 7.0], [0.0, 1.0]], [True, False])
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import LazyMemmapStorage


@dataclass(frozen=True)
class _Column:
    """Where one leaf lives in its dtype's packed tensor."""

    key: NestedKey
    dtype: torch.dtype
    start: int
    stop: int
    shape: torch.Size  # the leaf's shape per element


class PackedMemmapStorage(LazyMemmapStorage):
    """``LazyMemmapStorage`` with packed reads; takes the same arguments."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._packed: dict[torch.dtype, torch.Tensor] | None = None
        self._columns: list[_Column] = []

    def set(self, *args: Any, **kwargs: Any) -> None:
        self._packed = None  # repacked on the next read
        super().set(*args, **kwargs)

    def _pack(self) -> None:
        stored = self._storage[: self._len_along_dim0]
        groups: dict[torch.dtype, list[torch.Tensor]] = {}
        widths: dict[torch.dtype, int] = {}
        self._columns = []
        for key, leaf in stored.items(include_nested=True, leaves_only=True):
            flat = leaf.reshape(leaf.shape[0], -1)
            start = widths.get(leaf.dtype, 0)
            widths[leaf.dtype] = start + flat.shape[1]
            self._columns.append(_Column(key, leaf.dtype, start, widths[leaf.dtype], leaf.shape[1:]))
            groups.setdefault(leaf.dtype, []).append(flat)
        self._packed = {dtype: torch.cat(parts, dim=1) for dtype, parts in groups.items()}

    def get(self, index: Any) -> Any:
        if not isinstance(index, torch.Tensor) or not (self.initialized and isinstance(self._storage, TensorDictBase)):
            return super().get(index)
        if self._packed is None:
            self._pack()
        flat = index.reshape(-1)
        flat = torch.where(flat < 0, flat + self._len_along_dim0, flat)  # index_select reads no negative index
        rows = {dtype: packed.index_select(0, flat).view(*index.shape, packed.shape[1])
                for dtype, packed in self._packed.items()}
        batch = TensorDict({}, batch_size=index.shape)
        for column in self._columns:
            values = rows[column.dtype][..., column.start:column.stop]
            batch.set(column.key, values.reshape(index.shape + column.shape))
        return batch

