"""Checkpoints of a training run: method (networks, targets, optimizers), counters and RNG states.

Written atomically (temporary file, then rename); a damaged checkpoint is refused with its
path, never half-loaded.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from srtd_torchrl.errors import SrtdError

REQUIRED = ("method", "optimizers", "updates", "torch_rng", "sampler_rng")


class CheckpointError(SrtdError):
    """A checkpoint is unreadable or does not fit the run."""


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` to ``path`` atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Read a checkpoint, checking it has every part a resume needs."""
    try:
        payload = torch.load(path, weights_only=False)
    except Exception as err:  # torch raises several types for damaged files
        problem = f"unreadable checkpoint ({type(err).__name__}: {err}); delete it to restart"
        raise CheckpointError(path, None, problem) from None
    missing = [k for k in REQUIRED if k not in payload]
    if missing:
        raise CheckpointError(path, missing[0], "missing from the checkpoint; delete it to restart")
    return payload
