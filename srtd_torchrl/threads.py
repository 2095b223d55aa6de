"""How many CPU threads a command computes with, and how its idle threads wait.

PyTorch's CPU kernels run on an OpenMP team (GNU libgomp in the CPU wheels). By default the team
has one thread per core of the machine, and a thread that waits at a barrier spins before it
sleeps. A process alone on its cores loses nothing by that. Two such processes on the same cores
do: each spinning thread holds a core that its sibling in the other process needs, so every
parallel op waits a scheduler slice. On a 2-core EPYC, TD3+BC trained at 1.4 updates/s beside a
test run, against 20-30 alone (``benchmarks/contention.py`` measures it).

Two settings keep a shared machine from collapsing:

* **The wait policy.** :func:`wait_passively` sets ``OMP_WAIT_POLICY=PASSIVE`` (idle threads
  sleep at once) unless the user chose a policy (``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT`` set).
  OpenMP reads it once, when PyTorch loads its runtime, so ``srtd_torchrl/__init__.py`` calls it
  before anything imports torch. A Python session that imported torch earlier keeps its policy
  (the import says so with a :class:`LateWaitPolicyWarning`).
  ``OMP_WAIT_POLICY=ACTIVE`` brings the spinning back, for a machine that runs nothing else.
* **The thread count**, ``threads`` in ``conf/train.yaml``, ``conf/collect.yaml`` and
  ``conf/run.yaml`` (``--threads`` for the plain CLIs). ``auto`` gives this process its share of
  the cores: ``OMP_NUM_THREADS`` where the user (or joblib, in its workers) set it, else the cores
  this process may run on (its CPU affinity, capped by ``SLURM_CPUS_PER_TASK`` in a Slurm job)
  divided by the jobs the Hydra launcher runs at once (joblib's ``n_jobs`` in a multirun, else 1).

Example:
    >>> import torch
    >>> n = set_threads("auto")
    >>> n == resolve_threads("auto") and torch.get_num_threads() == n
    True
    >>> resolve_threads(3)
    3
    >>> resolve_threads(0, where="conf/collect.yaml")
    Traceback (most recent call last):
    ...
    srtd_torchrl.errors.SrtdError: conf/collect.yaml: threads: got 0, expected 'auto' or an integer >= 1
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
from collections.abc import Iterator

AUTO = "auto"
POLICY_VARIABLES = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")  # either one is the user's choice of policy
LONG_SPIN = 10_000  # idle turns beyond which a spinning thread holds a core other threads of the process need
_SPIN_SUFFIXES = {"k": 10**3, "m": 10**6, "g": 10**9, "t": 10**12}  # GOMP_SPINCOUNT's, as libgomp reads them
_late_policy = False  # torch had loaded OpenMP, with its default spinning, before wait_passively ran


def wait_passively() -> None:
    """Idle OpenMP threads of this process (and of its children) sleep instead of spinning, unless a
    policy was chosen in the environment. Takes effect only if PyTorch is not yet imported; if it is,
    only the children get the policy, and a warning says so (this process keeps libgomp's spinning)."""
    if any(name in os.environ for name in POLICY_VARIABLES):
        return
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    if "torch" in sys.modules:
        global _late_policy
        _late_policy = True
        warnings.warn("srtd_torchrl was imported after torch, so this process's OpenMP threads keep spinning "
                      "while idle (only its child processes wait passively); beside another job that can slow "
                      "it many times over. Import srtd_torchrl before torch, or set OMP_WAIT_POLICY before "
                      "starting Python (see srtd_torchrl/threads.py).", LateWaitPolicyWarning, stacklevel=2)


class LateWaitPolicyWarning(UserWarning):
    """The package set its wait policy after torch had loaded OpenMP, too late for this process."""


def wait_settings() -> dict[str, str | None]:
    """The wait-policy variables of this process's environment, as OpenMP read them if torch loaded after
    they were set (a benchmark records them beside its timings)."""
    return {name: os.environ.get(name) for name in POLICY_VARIABLES}


def idle_threads_spin() -> bool:
    """Whether this process's idle OpenMP threads spin more than ``LONG_SPIN`` turns before they sleep:
    ``OMP_WAIT_POLICY=ACTIVE``, a larger (or infinite) ``GOMP_SPINCOUNT``, no policy at all (libgomp spins
    300,000 turns), or the package's policy set after torch had loaded. Such a thread holds its core while
    the process's other threads (the row blocks' helpers) wait for it."""
    if _late_policy:
        return True
    count = os.environ.get("GOMP_SPINCOUNT")
    if count is not None:
        return _spin_turns(count) > LONG_SPIN
    return os.environ.get("OMP_WAIT_POLICY", "").strip().lower() != "passive"


def _spin_turns(count: str) -> float:
    """``GOMP_SPINCOUNT`` as a number of turns (``infinite``, or a count with an optional k/M/G/T suffix);
    a value libgomp would not read counts as its default 300,000."""
    text = count.strip().lower()
    if text in ("infinite", "infinity"):
        return float("inf")
    scale = _SPIN_SUFFIXES.get(text[-1:], 1)
    digits = text[:-1] if scale != 1 else text
    return int(digits) * scale if digits.isdigit() else 300_000


def usable_cores() -> int:
    """The cores this process may run on: its CPU affinity, capped by ``SLURM_CPUS_PER_TASK`` when set."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity call (macOS, Windows)
        cores = os.cpu_count() or 1
    slurm = os.environ.get("SLURM_CPUS_PER_TASK", "")
    if slurm.isdigit() and int(slurm) > 0:
        cores = min(cores, int(slurm))
    return max(cores, 1)


def jobs_at_once() -> int:
    """How many jobs the Hydra launcher runs side by side, this one included: joblib's ``n_jobs`` in a
    multirun (negative as joblib reads it: -1 is one per core), else 1 (a single run, the basic launcher's
    sequential sweep, one Slurm job)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode
    from omegaconf import OmegaConf

    if not HydraConfig.initialized():
        return 1
    hydra_cfg = HydraConfig.get()
    n_jobs = OmegaConf.select(hydra_cfg, "launcher.n_jobs", default=None)
    if hydra_cfg.mode != RunMode.MULTIRUN or not isinstance(n_jobs, int):
        return 1
    return max(n_jobs if n_jobs > 0 else usable_cores() + 1 + n_jobs, 1)


def resolve_threads(setting: int | str | None, *, where: str = "conf/train.yaml", key: str = "threads") -> int:
    """The thread count ``setting`` asks for: a positive integer as it is, ``auto`` (or null) this process's
    share of the cores (see the module docstring).

    Raises :class:`~srtd_torchrl.errors.SrtdError` naming ``where`` and ``key`` for anything else.
    """
    from srtd_torchrl.errors import SrtdError

    if setting is None or setting == AUTO:
        from_env = os.environ.get("OMP_NUM_THREADS", "")
        if from_env.isdigit() and int(from_env) > 0:
            return int(from_env)
        return max(usable_cores() // jobs_at_once(), 1)
    if isinstance(setting, bool) or not isinstance(setting, int) or setting < 1:
        raise SrtdError(where, key, f"got {setting!r}, expected {AUTO!r} or an integer >= 1")
    return setting


def set_threads(setting: int | str | None, *, where: str = "conf/train.yaml", key: str = "threads") -> int:
    """Give PyTorch's intra-op pool the threads ``setting`` asks for (:func:`resolve_threads`); returns the count."""
    import torch

    threads = resolve_threads(setting, where=where, key=key)
    torch.set_num_threads(threads)
    return threads


@contextlib.contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """PyTorch's intra-op pool at ``count`` threads inside the block, at the count it had before after it
    (also on an error).

    Example:
        >>> import torch
        >>> before = torch.get_num_threads()
        >>> with torch_threads(1):
        ...     inside = torch.get_num_threads()
        >>> inside, torch.get_num_threads() == before
        (1, True)
    """
    import torch

    before = torch.get_num_threads()
    if count != before:
        torch.set_num_threads(count)
    try:
        yield
    finally:
        if count != before:
            torch.set_num_threads(before)


def threads_argument(value: str) -> int | str:
    """``--threads`` of the plain CLIs, as argparse's ``type``: ``auto`` or a positive integer."""
    if value == AUTO:
        return value
    if value.isdigit() and int(value) > 0:
        return int(value)
    raise argparse.ArgumentTypeError(f"got {value!r}, expected {AUTO!r} or an integer >= 1")


def add_threads_argument(parser: argparse.ArgumentParser) -> None:
    """Give a plain CLI the ``--threads`` option; its main passes the value to :func:`set_threads`."""
    parser.add_argument("--threads", type=threads_argument, default=AUTO,
                        help="CPU threads: auto (default: this process's share of the usable cores) or a count")
