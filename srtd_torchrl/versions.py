"""Versions of the installed stack, recorded in every dataset and results file."""

from __future__ import annotations

from importlib import metadata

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
