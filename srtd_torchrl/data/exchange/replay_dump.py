"""A TorchRL replay-buffer dump of a dataset or a mix: ``TensorDictReplayBuffer.loads`` opens it.

The folder holds ``buffer/`` (TorchRL's ``dumps``, with the batch size its ``loads`` sets) and
``dump.json``, the capacity its storage must be built with (``loads`` needs exactly that size)
and the batch size.

Example:
    >>> export_replay_buffer(mix.data, "dump", batch_size=256)  # doctest: +SKIP
    >>> capacity = json.loads(Path("dump/dump.json").read_text())["capacity"]  # doctest: +SKIP
    >>> rb = TensorDictReplayBuffer(storage=LazyMemmapStorage(capacity))  # doctest: +SKIP
    >>> rb.loads("dump/buffer"); rb.sample().batch_size  # doctest: +SKIP
    torch.Size([256])
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from pathlib import Path

from tensordict import TensorDictBase
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer

DUMP_FILE = "dump.json"


def export_replay_buffer(data: TensorDictBase, path: str | Path, *, batch_size: int = 256) -> Path:
    """Dump ``data`` as a ``TensorDictReplayBuffer`` over a ``LazyMemmapStorage`` sampling ``batch_size``,
    atomically; returns the ``buffer/`` folder that ``loads`` reads."""
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path} exists; choose a new folder")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{uuid.uuid4().hex[:8]}")
    try:
        capacity = data.batch_size[0]
        buffer = TensorDictReplayBuffer(storage=LazyMemmapStorage(capacity, scratch_dir=tmp / "scratch"),
                                        batch_size=batch_size)
        buffer.extend(data.to_tensordict() if hasattr(data, "to_tensordict") else data)
        buffer.dumps(tmp / "buffer")
        (tmp / DUMP_FILE).write_text(json.dumps({"capacity": capacity, "batch_size": batch_size,
                                                 "buffer": "buffer"}, indent=2))
        shutil.rmtree(tmp / "scratch", ignore_errors=True)
        os.rename(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return path / "buffer"
