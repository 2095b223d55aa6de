"""Checkpoints of a training run: method (networks, targets, optimizers), counters and RNG states.

Written atomically (temporary file, then rename). The payload is stored with its SHA-256
(``torch.load`` alone does not notice a flipped byte inside a tensor), so a damaged
checkpoint is refused with its path, never half-loaded.
"""

from __future__ import annotations

import hashlib
import io
import os
from pathlib import Path
from typing import Any

import torch

from srtd_torchrl.atomic import temporary_sibling
from srtd_torchrl.errors import SrtdError

REQUIRED = ("method", "optimizers", "updates", "torch_rng", "sampler_rng")


class CheckpointError(SrtdError):
    """A checkpoint is unreadable or does not fit the run."""


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` (with its checksum) to ``path`` atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    blob = buffer.getvalue()
    tmp = temporary_sibling(path)
    torch.save({"sha256": hashlib.sha256(blob).hexdigest(), "payload": blob}, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: Path, *, required: tuple[str, ...] = REQUIRED) -> dict[str, Any]:
    """Read a checkpoint, checking it has every part in ``required`` (by default, what a resume needs)."""
    try:
        outer = torch.load(path, map_location="cpu", weights_only=False)
        blob = outer["payload"]
        if hashlib.sha256(blob).hexdigest() != outer["sha256"]:
            raise ValueError("checksum mismatch")
        payload = torch.load(io.BytesIO(blob), map_location="cpu", weights_only=False)
    except Exception as err:  # torch raises several types for damaged files
        problem = f"unreadable checkpoint ({type(err).__name__}: {err}); delete it to restart"
        raise CheckpointError(path, None, problem) from None
    missing = [k for k in required if k not in payload]
    if missing:
        raise CheckpointError(path, missing[0], "missing from the checkpoint; delete it to restart")
    return payload
