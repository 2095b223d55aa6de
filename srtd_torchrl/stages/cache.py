"""A cache of finished stage artifacts, shared by the runs that would train the same thing.

SRTD's ablations of the agent (normalization, conditioning, ``alpha``) and a sweep over them
train the same embedding stage in every run: same data, same settings, same seed. With
``stage_cache=<folder>`` (``conf/train.yaml``), a finished stage's files are kept under
``<folder>/<stage>/<key>/`` and a later run whose key matches copies them into its own run folder
instead of training again; the run folder stays complete on its own. The key is the SHA-256 of
everything the artifact depends on, written beside it in ``key.json``: the stage's arguments and
budget, the seed, each dataset's checksum in the mix's order, a hash of the inputs the stage
reads that earlier stages wrote (the quality ``R(s, a)``), the device, the float32 matmul precision,
the versions of the stack and a hash of this package's source, so that any change to the code
makes new entries. The thread count is not in it: a run that reuses an entry gets what a run with
the entry's thread count trained, which may differ from its own at float rounding.

Entries are written whole or not at all (a temporary folder, then a rename), and a damaged one is
refused by the checkpoint's checksum when it is read. A run holds an entry's claim
(:meth:`StageCache.claim`) while it fetches or trains it, so that runs started together, as a
sweep's jobs are, do not all train the same stage: the first trains it, the others wait for it
and then copy it. The claim is the kernel's file lock, so a killed run releases it.

Example:
    >>> cache = StageCache("runs/stage_cache")
    >>> key = cache.key("embedding", {"seed": 0, "n": 4})
    >>> len(key), cache.fetch("embedding", key, Path("runs/srtd/embedding"))  # no entry yet: nothing is copied
    (64, False)
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch

from srtd_torchrl.atomic import temporary_sibling, write_json_atomic
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.trainers.checkpoint import CheckpointError, load_checkpoint
from srtd_torchrl.versions import package_versions, source_fingerprint

KEY_FILE = "key.json"


def tensor_digest(tensor: torch.Tensor) -> str:
    """SHA-256 of a tensor's dtype, shape and bytes."""
    data = tensor.detach().cpu().contiguous()
    header = f"{data.dtype}{tuple(data.shape)}".encode()
    return hashlib.sha256(header + data.view(torch.uint8).numpy().tobytes()).hexdigest()


class StageCache:
    """Finished stage artifacts under ``root/<stage>/<key>/``.

    Args:
        root: the cache's folder (created on first store).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def key(self, stage: str, parts: dict[str, Any]) -> str:
        """The entry's key: ``parts``, the float32 matmul precision, and this install's versions and source."""
        return hashlib.sha256(json.dumps(self._record(stage, parts), sort_keys=True).encode()).hexdigest()

    def _record(self, stage: str, parts: dict[str, Any]) -> dict[str, Any]:
        return {"stage": stage, **parts, "matmul_precision": torch.get_float32_matmul_precision(),
                "versions": package_versions(), "source": source_fingerprint()}

    @contextlib.contextmanager
    def claim(self, stage: str, key: str) -> Iterator[None]:
        """Hold entry ``key`` of ``stage`` while this run fetches or trains it; another run that claims it
        meanwhile waits here (saying so on stderr) until this one is done."""
        path = self.root / ".claims" / f"{stage}-{key}.lock"  # beside the entries, not among them
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                print(f"stage cache: another run is training {stage} entry {key[:12]}; waiting for it to finish "
                      f"({path})", file=sys.stderr, flush=True)
                fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)

    def fetch(self, stage: str, key: str, folder: Path) -> bool:
        """Copy entry ``key``'s files into ``folder`` (created); ``False`` when there is no such entry."""
        entry = self.root / stage / key
        if not (entry / KEY_FILE).is_file():
            return False
        for path in entry.glob("*.pt"):  # a checkpoint's checksum, before anything is copied
            try:
                load_checkpoint(path, required=())
            except CheckpointError as err:
                problem = f"a damaged cache entry ({err}); delete the folder to train again"
                raise SrtdError(entry, None, problem) from None
        folder.mkdir(parents=True, exist_ok=True)
        for path in sorted(entry.rglob("*")):
            if path.is_file() and path.name != KEY_FILE:
                target = folder / path.relative_to(entry)
                target.parent.mkdir(parents=True, exist_ok=True)
                copy = temporary_sibling(target)  # a run killed mid-copy finds no half a checkpoint
                shutil.copyfile(path, copy)
                os.replace(copy, target)
        return True

    def store(self, stage: str, key: str, parts: dict[str, Any], folder: Path, files: list[str]) -> None:
        """Keep ``files`` of ``folder`` as entry ``key`` (a no-op when another run stored it first)."""
        entry = self.root / stage / key
        if entry.exists():
            return
        staging = self.root / stage / f".{key}.{uuid.uuid4().hex}.tmp"
        staging.mkdir(parents=True)
        for name in files:
            shutil.copyfile(folder / name, staging / name)
        write_json_atomic(staging / KEY_FILE, self._record(stage, parts))  # last: marks the entry complete
        try:
            os.rename(staging, entry)
        except OSError:  # another run renamed its copy first
            shutil.rmtree(staging, ignore_errors=True)
