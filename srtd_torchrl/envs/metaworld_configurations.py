"""The 50 fixed configurations of a Meta-World task, drawn once and kept on disk.

Two sources (``env.configurations``): ``mt1``, each task's own draw
(``metaworld.MT1(task, seed=benchmark_seed)``), and Meta-World's benchmarks, ``mt10`` or
``mt50`` (``metaworld.MT10(seed=benchmark_seed)``: the task's 50 configurations of that
benchmark, as the authors' code and Meta-World's own MT10 results use; they differ from the
task's MT1 draw for every task but the first). Meta-World draws configurations by building envs
and resetting them: about 1 s per task on a 2-core machine for MT1, seconds for a whole benchmark,
paid by every process that builds the task. The draw depends only on the task, the source, the
seed and Meta-World's version, so the first process that draws it writes it to
``$SRTD_TORCHRL_CACHE/metaworld-<version>/<task>[-<source>]-seed<k>.json`` (default folder
``~/.cache/srtd-torchrl``; an empty ``SRTD_TORCHRL_CACHE`` keeps nothing on disk) and the next
ones read it. A file whose checksum, task, seed or count does not match is drawn again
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
SOURCES = ("mt1", "mt10", "mt50")  # each task's own draw, or a benchmark's (metaworld.MT10 / MT50)
CONFIGURATIONS = ("mt1", "benchmark")  # env.configurations: each task's own draw, or its suite's benchmark's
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
def task_configurations(task: str, benchmark_seed: int = 0, source: str = "mt1") -> tuple:
    """The 50 ``metaworld.Task`` configurations of ``task`` from ``source``: kept on disk, or drawn and kept."""
    import metaworld

    if task not in metaworld.env_dict.ALL_V3_ENVIRONMENTS:
        raise EnvError("metaworld", "task", f"unknown Meta-World task {task!r} (expected a -v3 name)")
    if source not in SOURCES:
        raise EnvError("metaworld", "configurations", f"got {source!r}, expected one of {SOURCES}")
    path = _kept_at(task, benchmark_seed, source)
    kept = None if path is None else _read(path, task, benchmark_seed, source)
    if kept is not None:
        return kept
    drawn = _draw(task, benchmark_seed, source)
    if path is not None:
        _write(path, task, benchmark_seed, source, drawn)
    return drawn


def _draw(task: str, benchmark_seed: int, source: str) -> tuple:
    import metaworld

    if source == "mt1":
        return tuple(metaworld.MT1(task, seed=benchmark_seed).train_tasks)
    benchmark = _benchmark(source, benchmark_seed)
    if task not in benchmark.train_classes:
        raise EnvError("metaworld", "configurations", f"{task!r} is not a task of {source.upper()}; use 'mt1'")
    return tuple(t for t in benchmark.train_tasks if t.env_name == task)


@cache
def _benchmark(source: str, benchmark_seed: int):
    """``metaworld.MT10(seed=...)`` or ``MT50``, drawn once per process for all its tasks."""
    import metaworld

    return {"mt10": metaworld.MT10, "mt50": metaworld.MT50}[source](seed=benchmark_seed)


def _kept_at(task: str, benchmark_seed: int, source: str) -> Path | None:
    folder = cache_folder()
    if folder is None:
        return None
    name = f"{task}-seed{benchmark_seed}.json" if source == "mt1" else f"{task}-{source}-seed{benchmark_seed}.json"
    return folder / f"metaworld-{metadata.version('metaworld')}" / name


def _checksum(datas: list[bytes]) -> str:
    return hashlib.sha256(b"".join(hashlib.sha256(data).digest() for data in datas)).hexdigest()


def _read(path: Path, task: str, benchmark_seed: int, source: str) -> tuple | None:
    from metaworld import Task

    try:
        kept = json.loads(path.read_text())
        kept.setdefault("source", "mt1")  # files kept before sources existed were MT1 draws
        datas = [base64.b64decode(text, validate=True) for text in kept["configurations"]]
        expected = {"task": task, "source": source, "benchmark_seed": benchmark_seed, "sha256": _checksum(datas)}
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


def _write(path: Path, task: str, benchmark_seed: int, source: str, configurations: tuple) -> None:
    datas = [configuration.data for configuration in configurations]
    payload = {"task": task, "source": source, "benchmark_seed": benchmark_seed, "sha256": _checksum(datas),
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
