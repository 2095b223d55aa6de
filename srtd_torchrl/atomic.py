"""Atomic writes: a temporary sibling file, then a rename, so a reader never sees half a file.

A writer's temporary name carries its process id (``.<name>.tmp-<pid>``), so a later writer
removes only what dead writers left and never a running one's file.

Example:
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "results.json"
    ...     write_json_atomic(path, {"value": 1})
    ...     print(sorted(p.name for p in Path(folder).iterdir()), json.loads(path.read_text()))
    ['results.json'] {'value': 1}
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any


def temporary_sibling(path: Path) -> Path:
    """A fresh temporary name next to ``path`` (``.<name>.tmp-<pid>``), after deleting those that writers no
    longer running left; a running writer's temporary file is its own and stays."""
    for stale in path.parent.glob(f".{path.name}.tmp-*"):
        if not written_by_a_running_process(stale):
            stale.unlink(missing_ok=True)
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def remove_writers_leftovers(folder: Path) -> list[Path]:
    """Delete, anywhere under ``folder``, the ``.<name>.tmp-<pid>`` files (:func:`temporary_sibling`) and the
    ``.srtd-export.tmp-<pid>`` folders (a Minari export's staging) of writers that no longer run."""
    removed = []
    for path in sorted(Path(folder).rglob(".*.tmp-*")):
        if not path.name.rpartition(".tmp-")[2].isdigit() or written_by_a_running_process(path):
            continue  # a dataset's own unfinished folder (store layout) or a live writer's
        shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(missing_ok=True)
        removed.append(path)
    return removed


def writer_pid(temporary: Path) -> int | None:
    """The process id in a temporary's name: ``.<name>.tmp-<pid>``, or ``.<name>.tmp-<pid>-<tag>`` (a dataset's)."""
    pid = temporary.name.rpartition(".tmp-")[2].split("-")[0]
    return int(pid) if pid.isdigit() and int(pid) > 0 else None


def written_by_a_running_process(temporary: Path) -> bool:
    """Whether another process of this machine that runs now wrote ``temporary`` (its name carries the writer's pid,
    :func:`writer_pid`)."""
    pid = writer_pid(temporary)
    if pid is None or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)  # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, under another user
        return True
    return True


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file (flushed to disk) and a rename."""
    tmp = temporary_sibling(path)
    with open(tmp, "w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def write_json_atomic(path: Path, payload: Any) -> None:
    """Write ``payload`` as indented JSON to ``path`` through a temporary file and a rename."""
    write_text_atomic(path, json.dumps(payload, indent=2, sort_keys=False) + "\n")
