"""The 50 fixed configurations of a Meta-World task, drawn once and kept on disk.

Meta-World draws a task's configurations by building its env and resetting it 50 times
(``metaworld.MT1(task, seed=benchmark_seed)``): about 1 s per task on a 2-core machine, paid by
every process that builds the task, so 10 s for an MT10 evaluator and a minute for an MT50 one.
The draw depends only on the task, the seed and Meta-World's version, so the first process that
draws it writes it to ``$SRTD_TORCHRL_CACHE/metaworld-<version>/<task>-seed<k>.json`` (default
folder ``~/.cache/srtd-torchrl``; an empty ``SRTD_TORCHRL_CACHE`` keeps nothing on disk) and the
next ones read it. A file whose checksum, task, seed or count does not match is drawn again
and rewritten; it is never trusted.

Example:
    >>> configurations = task_configurations("reach-v3")
    >>> len(configurations), configurations[0].env_name
    (50, 'reach-v3')
"""

from __future__ import annotations

import base64
import contextlib
import hashlib
import json
import os
import secrets
import time
import warnings
from functools import cache
from importlib import metadata
from pathlib import Path

from srtd_torchrl.errors import EnvError

NUM_CONFIGURATIONS = 50  # Meta-World's fixed goal/object positions per task
CACHE_VARIABLE = "SRTD_TORCHRL_CACHE"
STALE_TEMPORARY_S = 600.0  # a temporary file this old belongs to a writer that was killed


class ConfigurationCacheWarning(UserWarning):
    """The configurations could not be kept on disk, or a kept file was damaged and drawn again."""


def cache_folder() -> Path | None:
    """Where configurations are kept: ``$SRTD_TORCHRL_CACHE`` or ``~/.cache/srtd-torchrl``; None when it is ``""``."""
    folder = os.environ.get(CACHE_VARIABLE)
    if folder is None:
        return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "srtd-torchrl"
    return Path(folder) if folder else None


@cache
def task_configurations(task: str, benchmark_seed: int = 0) -> tuple:
    """The 50 ``metaworld.Task`` configurations of ``task``: from disk when kept, else drawn and kept."""
    import metaworld

    if task not in metaworld.env_dict.ALL_V3_ENVIRONMENTS:
        raise EnvError("metaworld", "task", f"unknown Meta-World task {task!r} (expected a -v3 name)")
    path = _kept_at(task, benchmark_seed)
    kept = None if path is None else _read(path, task, benchmark_seed)
    if kept is not None:
        return kept
    drawn = tuple(metaworld.MT1(task, seed=benchmark_seed).train_tasks)
    if path is not None:
        _write(path, task, benchmark_seed, drawn)
    return drawn


def _kept_at(task: str, benchmark_seed: int) -> Path | None:
    folder = cache_folder()
    if folder is None:
        return None
    return folder / f"metaworld-{metadata.version('metaworld')}" / f"{task}-seed{benchmark_seed}.json"


def _checksum(datas: list[bytes]) -> str:
    return hashlib.sha256(b"".join(hashlib.sha256(data).digest() for data in datas)).hexdigest()


def _read(path: Path, task: str, benchmark_seed: int) -> tuple | None:
    from metaworld import Task

    try:
        kept = json.loads(path.read_text())
        datas = [base64.b64decode(text, validate=True) for text in kept["configurations"]]
        expected = {"task": task, "benchmark_seed": benchmark_seed, "sha256": _checksum(datas)}
        problem = next((f"{key}: got {kept[key]!r}, expected {want!r}" for key, want in expected.items()
                        if kept[key] != want), None)
        if problem is None and len(datas) != NUM_CONFIGURATIONS:
            problem = f"configurations: got {len(datas)}, expected {NUM_CONFIGURATIONS}"
    except (FileNotFoundError, NotADirectoryError):  # not kept yet
        return None
    except (OSError, ValueError, KeyError, TypeError) as err:  # unreadable, not JSON, not base64, a key missing
        problem = f"unreadable ({type(err).__name__}: {err})"
    if problem is not None:
        warnings.warn(f"{path}: {problem}; drawing the configurations again", ConfigurationCacheWarning, stacklevel=3)
        return None
    return tuple(Task(env_name=task, data=data) for data in datas)


def _write(path: Path, task: str, benchmark_seed: int, configurations: tuple) -> None:
    datas = [configuration.data for configuration in configurations]
    payload = {"task": task, "benchmark_seed": benchmark_seed, "sha256": _checksum(datas),
               "configurations": [base64.b64encode(data).decode() for data in datas]}
    # a name of its own and an age-based cleanup, not srtd_torchrl.atomic's temporary_sibling, whose pid test
    # knows only this machine's processes: machines that share a cache folder may draw one task at once
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale_temporaries(path)
        with open(tmp, "x") as out:  # the user's umask decides who may read it, as for any cache
            json.dump(payload, out)
        os.replace(tmp, path)  # concurrent writers of one draw write the same content
    except OSError as err:  # the run goes on without keeping them
        warnings.warn(f"{path.parent}: cannot keep Meta-World configurations there ({err}); set {CACHE_VARIABLE} "
                      "to a writable folder, or to '' to keep none", ConfigurationCacheWarning, stacklevel=3)
    finally:
        with contextlib.suppress(OSError):  # gone after the rename, or never made
            tmp.unlink()


def _remove_stale_temporaries(path: Path) -> None:
    """Delete the temporary files of writers killed mid-write (a write takes milliseconds)."""
    for stale in path.parent.glob(f".{path.name}.tmp-*"):
        try:
            if time.time() - stale.stat().st_mtime > STALE_TEMPORARY_S:
                stale.unlink()
        except FileNotFoundError:  # its writer, or another cleaner, got there first
            pass
