"""An append-only, chunked record of every episode a behaviour source produced.

Chunks are written atomically (temporary file, then rename), one per checkpoint, so the
stream always matches the last checkpoint: a resumed collector drops chunks written after the
checkpoint it restarts from, and nothing is recorded twice.

Example:
    >>> import tempfile, torch
    >>> from tensordict import TensorDict
    >>> root = tempfile.TemporaryDirectory()
    >>> stream = EpisodeStream(root.name)
    >>> stream.append([TensorDict({"x": torch.zeros(3)}, batch_size=[3])])
    1
    >>> len(stream.episodes())
    1
    >>> root.cleanup()
"""

from __future__ import annotations

import os
from pathlib import Path

import torch
from tensordict import TensorDict

from srtd_torchrl.atomic import temporary_sibling
from srtd_torchrl.errors import DatasetError


class EpisodeStream:
    """Episodes in order, stored as ``chunk_000000.pt``, ``chunk_000001.pt``, ... under ``folder``."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    def chunks(self) -> list[Path]:
        return sorted(self.folder.glob("chunk_*.pt"))

    def append(self, episodes: list[TensorDict]) -> int:
        """Write one chunk; returns the number of chunks."""
        index = len(self.chunks())
        target = self.folder / f"chunk_{index:06d}.pt"
        tmp = temporary_sibling(target)
        torch.save([(episode.batch_size[0], episode.to_dict()) for episode in episodes], tmp)
        os.replace(tmp, target)
        return index + 1

    def truncate(self, num_chunks: int) -> None:
        """Drop chunks past the first ``num_chunks`` (written after the checkpoint being resumed)."""
        for path in self.chunks()[num_chunks:]:
            path.unlink()
        for path in self.folder.glob(".chunk_*.tmp-*"):
            path.unlink()

    def episodes(self) -> list[TensorDict]:
        """Every recorded episode, in order."""
        found = []
        for path in self.chunks():
            try:
                raw = torch.load(path, weights_only=True)
            except Exception as err:  # torch raises several types for a damaged file
                raise DatasetError(path, None, f"unreadable stream chunk ({err})") from None
            found.extend(TensorDict.from_dict(item, batch_size=[length]) for length, item in raw)
        return found
