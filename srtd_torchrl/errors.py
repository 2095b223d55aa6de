"""Errors raised on bad input, each naming where the problem is and what was expected.

Every error the package raises for bad input derives from :class:`SrtdError`. The
command-line entry points catch it, print its one-line message and exit with status 2, so
a user sees ``<file>: <key>: <problem>`` instead of a traceback.
"""

from __future__ import annotations

from pathlib import Path


class SrtdError(Exception):
    """Base class for bad-input errors: one line naming the place, the key and the problem."""

    def __init__(self, where: str | Path, key: str | None, problem: str) -> None:
        self.where = str(where)
        self.key = key
        self.problem = problem
        head = f"{self.where}: {key}: " if key else f"{self.where}: "
        super().__init__(head + problem)


class DatasetError(SrtdError):
    """A stored dataset is missing, malformed, corrupted or does not match what was asked."""


class MixError(SrtdError):
    """A dataset mix is malformed or cannot be assembled from the store."""


class EnvError(SrtdError):
    """An environment suite or task name is unknown or misconfigured."""
