"""Errors raised on bad input, each naming where the problem is and what was expected.

Every error the package raises for bad input derives from :class:`SrtdError`. The
command-line entry points catch it, print its one-line message and exit with status 2, so
a user sees ``<file>: <key>: <problem>`` instead of a traceback.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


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


def exit_on_bad_input(prog: str) -> Callable[[Callable[..., T]], Callable[..., T]]:
    """Decorate a command's main: bad input prints ``prog: error: <one line>`` and exits with 2.

    Bad input is an :class:`SrtdError`, or an ``OSError`` from the file system (a full disk, a
    read-only or unwritable folder), reported with the file it concerns. ``SystemExit`` passes
    through Hydra's own error reporting, so this works inside ``@hydra.main`` apps too.
    """

    def wrap(fn: Callable[..., T]) -> Callable[..., T]:
        @functools.wraps(fn)
        def run(*args: Any, **kwargs: Any) -> T:
            try:
                return fn(*args, **kwargs)
            except SrtdError as err:
                print(f"{prog}: error: {err}", file=sys.stderr)
                raise SystemExit(2) from None
            except OSError as err:
                where = f"{err.filename}: " if err.filename else ""
                print(f"{prog}: error: {where}{err.strerror or err} (nothing already written was changed)",
                      file=sys.stderr)
                raise SystemExit(2) from None

        return run

    return wrap
