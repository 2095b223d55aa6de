"""One writer per folder: an exclusive, non-blocking file lock (a run folder, a task's collection).

Example:
    >>> import tempfile
    >>> busy = "another srtd-train is writing this run folder"
    >>> with tempfile.TemporaryDirectory() as folder, FolderLock(folder, busy=busy):
    ...     FolderLock(folder, busy=busy).__enter__()
    Traceback (most recent call last):
    ...
    srtd_torchrl.folder_lock.FolderBusyError: .../.lock: another srtd-train is writing this run folder
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from types import TracebackType

from srtd_torchrl.errors import SrtdError


class FolderBusyError(SrtdError):
    """Another process holds the folder's lock."""


class FolderLock:
    """``with FolderLock(folder, busy=...):`` holds ``folder/.lock``; a second holder fails at once with ``busy``.

    The lock is the kernel's (``flock``), so a killed writer releases it automatically.
    """

    error = FolderBusyError

    def __init__(self, folder: str | Path, *, busy: str) -> None:
        self.path = Path(folder) / ".lock"
        self.busy = busy
        self._fd: int | None = None

    def __enter__(self) -> FolderLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise self.error(self.path, None, self.busy) from None
        self._fd = fd
        return self

    def __exit__(self, exc_type: type | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None
