"""Versions of the installed stack, recorded in every dataset and results file, and a fingerprint of this
package's own source (recorded in results files, and part of every stage-cache key)."""

from __future__ import annotations

import functools
import hashlib
from importlib import metadata
from pathlib import Path

_PACKAGES = (
    "srtd-torchrl", "torch", "torchrl", "tensordict", "gymnasium", "metaworld", "mujoco",
    "numpy", "stable-baselines3",
)


def package_versions() -> dict[str, str]:
    """``{distribution: version}`` for the packages of this stack that are installed."""
    found = {}
    for name in _PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return found


@functools.cache
def source_fingerprint() -> str:
    """SHA-256 of every ``.py`` file of the installed ``srtd_torchrl`` package, by relative path: two runs
    with the same fingerprint ran the same code, whatever the version number says."""
    root = Path(__file__).parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()
