"""One collector per task and data root: the task's work folder locked with :class:`FolderLock`."""

from __future__ import annotations

from pathlib import Path

from srtd_torchrl.folder_lock import FolderBusyError, FolderLock


class CollectorBusyError(FolderBusyError):
    """Another process holds the task's lock."""


class TaskLock(FolderLock):
    """``with TaskLock(work_dir):`` holds ``work_dir/.lock``; a second collector fails at once."""

    error = CollectorBusyError

    def __init__(self, work_dir: Path) -> None:
        super().__init__(work_dir, busy="another collector is working on this task; wait for it")
