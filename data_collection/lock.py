"""One collector per task and data root: an exclusive, non-blocking file lock."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from types import TracebackType

from srtd_torchrl.errors import SrtdError


class CollectorBusyError(SrtdError):
    """Another process holds the task's lock."""


class TaskLock:
    """``with TaskLock(work_dir):`` holds ``work_dir/.lock``; a second holder fails at once.

    The lock is the kernel's (``flock``), so a killed collector releases it automatically.
    """

    def __init__(self, work_dir: Path) -> None:
        self.path = Path(work_dir) / ".lock"
        self._fd: int | None = None

    def __enter__(self) -> TaskLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise CollectorBusyError(
                self.path, None, "another collector is working on this task; wait for it"
            ) from None
        self._fd = fd
        return self

    def __exit__(self, exc_type: type | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None
