"""Helpers of the reliability suite: run a command as a subprocess, SIGKILL it at a chosen moment."""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from srtd_torchrl.data import QUALITIES, DatasetStore


def command(module: str, *args: str) -> list[str]:
    return [sys.executable, "-m", module, *args]


def kill_after(cmd: list[str], seconds: float, *, cwd: Path | None = None,
               after_writing: tuple[Path, str] | None = None, writes: int = 1, patience: float = 300.0) -> bool:
    """Start ``cmd`` and SIGKILL it ``seconds`` later; True when it was still running (really killed).

    With ``after_writing=(folder, pattern)`` the ``seconds`` count from the moment files matching the
    glob ``pattern`` in ``folder`` have been written ``writes`` times since the start (a checkpoint,
    say), so that the kill lands in the command's work rather than in its imports, which take anywhere
    from 3 to 10 s on the 2-core machines this suite runs on. A kill at ``seconds=0`` after the
    ``writes``-th write lands at one point of the work on any machine and under any load.
    """
    return _watch(cmd, seconds, cwd=cwd, after_writing=after_writing, writes=writes, patience=patience).killed


def seconds_of_work(cmd: list[str], *, after_writing: tuple[Path, str], cwd: Path | None = None,
                    patience: float = 300.0) -> float:
    """Run ``cmd`` to its end (it must succeed): the seconds from its first write matching ``after_writing`` to
    its end, the work that kill moments can land in (it differs from machine to machine by 3x and more)."""
    return _finished(cmd, after_writing=after_writing, cwd=cwd, patience=patience).armed_for


def writes_of_work(cmd: list[str], *, after_writing: tuple[Path, str], cwd: Path | None = None,
                   patience: float = 300.0) -> int:
    """Run ``cmd`` to its end (it must succeed): how many times it wrote files matching ``after_writing``
    (a collection's checkpoints), for a kill after one of them (:func:`kill_after`'s ``writes``)."""
    return _finished(cmd, after_writing=after_writing, cwd=cwd, patience=patience).writes


def _finished(cmd: list[str], *, after_writing: tuple[Path, str], cwd: Path | None, patience: float) -> Watched:
    watched = _watch(cmd, math.inf, cwd=cwd, after_writing=after_writing, writes=1, patience=patience)
    assert watched.returncode == 0, watched.stderr_tail
    assert not math.isnan(watched.armed_for), f"{cmd}: wrote nothing matching {after_writing}"
    return watched


@dataclass
class Watched:
    """What one start of a command did: killed or not, its exit status, how long it worked, its stderr's end."""

    killed: bool
    returncode: int
    armed_for: float  # seconds from the arming write (or the start) to the end; nan: no such write
    stderr_tail: str
    writes: int  # the matching writes seen (each file's new inode, time or size at a 20 ms poll)


def _watch(cmd: list[str], seconds: float, *, cwd: Path | None, after_writing: tuple[Path, str] | None,
           writes: int, patience: float) -> Watched:
    start = time.time()
    armed_at = start if after_writing is None else None  # when the ``seconds`` began to count
    killed, seen = False, _Writes(start)
    with tempfile.TemporaryFile() as stderr:
        process = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=stderr, cwd=cwd)
        try:
            while process.poll() is None:
                now = time.time()
                if after_writing is not None:
                    seen.look(*after_writing)
                if armed_at is None and seen.count >= writes:
                    armed_at = now
                if armed_at is None:
                    assert now - start < patience, f"{cmd}: nothing matching {after_writing} after {patience} s"
                elif now - armed_at >= seconds:
                    process.kill()  # SIGKILL
                    killed = True
                    break
                time.sleep(0.02)
        finally:
            if process.poll() is None:
                process.kill()
            process.wait()
        end = time.time()
        stderr.seek(0)
        tail = stderr.read()[-3000:].decode(errors="replace")
    if after_writing is not None and not killed:
        seen.look(*after_writing)  # the last checkpoint, written just before the end
    return Watched(killed, process.returncode, math.nan if armed_at is None else end - armed_at, tail, seen.count)


class _Writes:
    """The writes of files matching a glob since ``start``, counted from their states at each look: a file
    that is new, or has another inode (an atomic rename), time or size, is one write."""

    def __init__(self, start: float) -> None:
        self.start, self.count, self._states = start, 0, {}

    def look(self, folder: Path, pattern: str) -> None:
        for path in folder.glob(pattern):
            try:
                stat = path.stat()
            except FileNotFoundError:  # renamed or removed between the listing and the stat
                continue
            state = (stat.st_ino, stat.st_mtime_ns, stat.st_size)
            if stat.st_mtime >= self.start and self._states.get(path) != state:
                self._states[path] = state
                self.count += 1


def run_ok(cmd: list[str], *, cwd: Path | None = None, timeout: int = 600) -> subprocess.CompletedProcess:
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def checksums(root: Path, suite: str = "mt10") -> dict[tuple[str, str], str]:
    store = DatasetStore(root)
    return {(e.task, e.quality): store.load(suite, e.task, e.quality).metadata.checksum
            for e in store.entries() if e.quality in QUALITIES}


def leftovers(root: Path) -> list[Path]:
    """Temporary files or folders of interrupted writes, anywhere under ``root``."""
    return [p for p in root.rglob("*") if ".tmp" in p.name]


@pytest.fixture
def bad_input():
    """Run a command that must fail on bad input: exit status 2 and one error line, no traceback."""

    def check(cmd: list[str], match: str, *, cwd: Path | None = None) -> str:
        done = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=300)
        lines = [line for line in done.stderr.splitlines() if "error:" in line]
        assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
        assert "Traceback" not in done.stderr, done.stderr[-2000:]
        assert len(lines) == 1 and match in lines[0], done.stderr[-2000:]
        return lines[0]

    return check
