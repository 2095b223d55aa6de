"""The training data of a mix as one TorchRL replay buffer over a memmap storage.

Two ways to sample:

* ``sampling="transition"``: uniform transitions (TorchRL's ``RandomSampler``), batch ``[B]``;
* ``sampling="window"``: sub-trajectory windows (:class:`~srtd_torchrl.data.samplers.WindowSampler`),
  batch ``[B, past + future]`` with a ``window_mask``.

Sampling is driven by the buffer's own ``torch.Generator`` seeded with ``seed``, so two
buffers built with one seed give the same batches.

Example:
    >>> rb = make_mix_buffer(mix, batch_size=256, sampling="window", past=4, future=4, seed=0)  # doctest: +SKIP
    >>> rb.sample()["observation"].shape  # doctest: +SKIP
    torch.Size([256, 8, 39])
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.data import RandomSampler, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import Sampler

from srtd_torchrl.data.mix_data import MixData
from srtd_torchrl.data.packed_storage import PackedMemmapStorage
from srtd_torchrl.data.samplers import WindowSampler
from srtd_torchrl.errors import MixError

SAMPLINGS = ("transition", "window")


def make_mix_buffer(
    mix: MixData,
    *,
    batch_size: int,
    sampling: str = "transition",
    past: int = 4,
    future: int = 4,
    seed: int = 0,
    scratch_dir: str | Path | None = None,
) -> TensorDictReplayBuffer:
    """A replay buffer holding every transition of ``mix``.

    Args:
        mix: the assembled mix (:func:`~srtd_torchrl.data.mix_data.load_mix`).

    Keyword Args:
        batch_size: samples per batch (windows in ``window`` mode).
        sampling: ``"transition"`` or ``"window"``.
        past: window positions before the centre (paper n = 4).
        future: window positions from the centre on (paper n = 4).
        seed: seed of the buffer's generator.
        scratch_dir: folder of the memmap storage (default: a temporary folder).
    """
    size = mix.data.batch_size[0]
    if sampling not in SAMPLINGS:
        raise MixError(mix.spec.source, "sampling", f"got {sampling!r}, expected one of {SAMPLINGS}")
    if batch_size < 1 or batch_size > size:
        raise MixError(
            mix.spec.source, "batch_size", f"got {batch_size}, expected 1..{size} (the mix holds {size} transitions)"
        )
    sampler = None
    if sampling == "window":
        start, end = mix.episode_bounds
        sampler = WindowSampler(start, end, past=past, future=future)
    return memmap_buffer(mix.data, sampler=sampler, batch_size=batch_size, seed=seed, scratch_dir=scratch_dir)


def memmap_buffer(
    data: TensorDictBase, *, sampler: Sampler | None = None, batch_size: int, seed: int = 0,
    scratch_dir: str | Path | None = None,
) -> TensorDictReplayBuffer:
    """A seeded ``TensorDictReplayBuffer`` over a memmap storage holding ``data`` (uniform
    transitions unless a ``sampler`` is given); batches are read from a packed copy
    (:class:`~srtd_torchrl.data.packed_storage.PackedMemmapStorage`)."""
    buffer = TensorDictReplayBuffer(
        storage=PackedMemmapStorage(data.batch_size[0], scratch_dir=scratch_dir),
        sampler=sampler or RandomSampler(),
        batch_size=batch_size,
        generator=torch.Generator().manual_seed(seed),
    )
    buffer.extend(data)
    return buffer
