"""Buffers that training gets back from one update to the next, so its largest activations are
written into memory the process already has.

An embedding pre-training update at the paper's batch writes about 70 MB of hidden activations
(16,384 rows of the skill decoder, 10,240 of the task decoder). Freed at the end of each update,
glibc hands them back to the system, and the next update takes them again page by page: 8,000-12,000
minor page faults and 31-42 ms of system time per update on the Zen 4 EPYC VM of
``benchmarks/README.md``. :class:`Workspace` keeps such buffers and hands one out again only when nothing
else holds it: no autograd graph has it saved, and no tensor view or numpy array shares its memory.
Until then a caller gets another buffer, so a graph kept alive (``retain_graph``, a second forward
before the backward) is never written over; past ``max_bytes`` kept, new buffers are not kept.
Buffers under ``min_bytes`` are not kept either: the allocator hands small ones back from its free
lists, warm in cache, and keeping the fused TD3+BC step's (1-3 MB) apart made it 2% slower.

Example:
    >>> workspace = Workspace(min_bytes=0, max_bytes=1 << 20)
    >>> a = workspace.empty(4, 8)
    >>> b = workspace.empty(4, 8)  # ``a`` is still held here: another buffer
    >>> b.data_ptr() != a.data_ptr()
    True
    >>> pointer = a.data_ptr()
    >>> del a, b
    >>> workspace.empty(4, 8).data_ptr() == pointer  # nothing holds it now: the same memory again
    True
"""

from __future__ import annotations

import math
import sys
import threading

import torch

WORKSPACE_BYTES = 1 << 29  # at most 512 MB kept (pre-training keeps about 70 MB)
MIN_KEPT_BYTES = 1 << 22  # smaller buffers come from the allocator: pre-training's decoders' are 10-16 MB


class Workspace:
    """Kept buffers by shape and dtype; :meth:`empty` returns one that only the workspace holds, or a new one.

    Keyword Args:
        min_bytes: the smallest buffer kept; smaller ones are plain ``torch.empty`` ones.
        max_bytes: the most memory kept; buffers asked for beyond it are plain ``torch.empty`` ones.
    """

    def __init__(self, *, min_bytes: int = MIN_KEPT_BYTES, max_bytes: int = WORKSPACE_BYTES) -> None:
        self.min_bytes, self.max_bytes, self.kept_bytes = int(min_bytes), int(max_bytes), 0
        self._buffers: dict[tuple[tuple[int, ...], torch.dtype], list[torch.Tensor]] = {}
        self._lock = threading.Lock()

    def empty(self, *shape: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """An uninitialized CPU tensor of ``shape`` and ``dtype``."""
        size = math.prod(shape) * dtype.itemsize
        if size < self.min_bytes:
            return torch.empty(shape, dtype=dtype)
        with self._lock:
            kept = self._buffers.setdefault((shape, dtype), [])
            for buffer, owners in zip(kept, _owners(kept), strict=True):
                if owners == _FREE:
                    return buffer
            buffer = torch.empty(shape, dtype=dtype)
            if _FREE is not None and self.kept_bytes + size <= self.max_bytes:
                kept.append(buffer)
                self.kept_bytes += size
            return buffer


def _owners(kept: list[torch.Tensor]) -> list[tuple[int, int, int]]:
    """For each tensor: its Python references, the owners of the tensor itself (autograd's saved tensors,
    views' bases) and those of its memory (views, numpy arrays)."""
    return [(sys.getrefcount(t), t._use_count(), torch._C._storage_Use_Count(t.untyped_storage()._cdata))
            for t in kept]


def _free_owners() -> tuple[int, int, int] | None:
    """What :func:`_owners` reads for a kept tensor nothing else holds, if a Python reference, a view, a numpy
    array and autograd's saving it each read otherwise in this Python and PyTorch; ``None`` (keep nothing)
    if not."""
    kept = [torch.empty(2)]
    (free,) = _owners(kept)
    held = kept[0]
    (with_reference,) = _owners(kept)
    del held
    view = kept[0].view(2, 1)
    (with_view,) = _owners(kept)
    del view
    array = kept[0].numpy()
    (with_array,) = _owners(kept)
    del array
    y = torch.ones(2, requires_grad=True) * kept[0]  # autograd saves kept[0] for the ones' gradient
    (saved,) = _owners(kept)
    del y
    held_elsewhere = (with_reference, with_view, with_array, saved)
    return free if free not in held_elsewhere and _owners(kept) == [free] else None


_FREE = _free_owners()
