"""A TorchRL replay-buffer dump of a dataset or a mix: ``TensorDictReplayBuffer.loads`` opens it.

Example:
    >>> export_replay_buffer(mix.data, "dump/")  # doctest: +SKIP
    >>> rb = TensorDictReplayBuffer(storage=LazyMemmapStorage(n)); rb.loads("dump/")  # doctest: +SKIP
"""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path

from tensordict import TensorDictBase
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer


def export_replay_buffer(data: TensorDictBase, path: str | Path) -> Path:
    """Dump ``data`` as a ``TensorDictReplayBuffer`` over a ``LazyMemmapStorage``, atomically."""
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path} exists; choose a new folder")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{uuid.uuid4().hex[:8]}")
    try:
        buffer = TensorDictReplayBuffer(storage=LazyMemmapStorage(data.batch_size[0], scratch_dir=tmp / "scratch"))
        buffer.extend(data.to_tensordict() if hasattr(data, "to_tensordict") else data)
        buffer.dumps(tmp / "buffer")
        shutil.rmtree(tmp / "scratch", ignore_errors=True)
        os.rename(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return path / "buffer"
