"""Dataset mixes: which quality each task of a suite trains on (the rows of the paper's tables).

A mix gives counts per quality, e.g. ``MR 5, RP 3, ME 2`` for MT10. Tasks are assigned to
qualities by a deterministic rule:

* ``ordered`` (default): walk the suite's tasks in suite order and fill the qualities in the
  order the mix writes them: with ``MR 5, RP 3, ME 2`` on MT10, the first five tasks
  (reach ... drawer-open) get MR, the next three RP, the last two ME.
* ``shuffled``: the same fill over the tasks permuted by ``numpy.random.default_rng(seed)``.

``overrides`` pin a task to a quality first; they count toward that quality, and the rule
fills the remaining counts with the remaining tasks. The paper does not publish its
assignment, so the rule is the project's choice, stated in every results file.

Example:
    >>> mix = MixSpec.parse("MR 5, RP 3, ME 2", suite="mt10")
    >>> tasks = [f"t{i}" for i in range(10)]
    >>> list(mix.assign(tasks).values())
    ['MR', 'MR', 'MR', 'MR', 'MR', 'RP', 'RP', 'RP', 'ME', 'ME']
    >>> MixSpec.parse("MR 5, RP 3, ME 2", suite="mt10", overrides={"t9": "MR"}).assign(tasks)["t4"]
    'RP'
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from srtd_torchrl.data.format import QUALITIES
from srtd_torchrl.errors import MixError

RULES = ("ordered", "shuffled")
_TERM = re.compile(r"^\s*([A-Za-z][A-Za-z-]*)\s+(\d+)\s*$")


@dataclass(frozen=True)
class MixSpec:
    """How many tasks of ``suite`` get each quality, and how tasks are assigned.

    Args:
        name: the mix's name (its config file, e.g. ``mr5_rp3_me2``).
        suite: the suite it is meant for.
        counts: ``{quality: number of tasks}``, in the order the fill follows.
        rule: ``"ordered"`` or ``"shuffled"``.
        seed: seed of the ``shuffled`` rule.
        overrides: ``{task: quality}`` pinned before the rule runs.
        source: where the spec came from, for error messages.
    """

    name: str
    suite: str
    counts: dict[str, int]
    rule: str = "ordered"
    seed: int = 0
    overrides: dict[str, str] = field(default_factory=dict)
    source: str = "mix"

    def __post_init__(self) -> None:
        if not self.counts:
            raise MixError(self.source, "counts", "empty, expected e.g. {MR: 5, RP: 3, ME: 2}")
        for quality, count in self.counts.items():
            if quality not in QUALITIES:
                raise MixError(self.source, f"counts.{quality}", f"unknown quality, expected one of {QUALITIES}")
            if not isinstance(count, int) or isinstance(count, bool) or count < 0:
                raise MixError(self.source, f"counts.{quality}", f"got {count!r}, expected a non-negative integer")
        if self.rule not in RULES:
            raise MixError(self.source, "rule", f"got {self.rule!r}, expected one of {RULES}")
        for task, quality in self.overrides.items():
            if quality not in self.counts:
                raise MixError(
                    self.source, f"overrides.{task}", f"quality {quality!r} is not in counts {list(self.counts)}"
                )

    @property
    def label(self) -> str:
        """The paper's notation, e.g. ``MR 5, RP 3, ME 2``."""
        return ", ".join(f"{q} {c}" for q, c in self.counts.items())

    @classmethod
    def parse(cls, text: str, *, suite: str, name: str | None = None, **kwargs: Any) -> MixSpec:
        """Parse ``"MR 5, RP 3, ME 2"`` (comma-separated ``QUALITY COUNT`` terms)."""
        counts: dict[str, int] = {}
        for term in text.split(","):
            match = _TERM.match(term)
            if not match:
                raise MixError(
                    kwargs.get("source", "mix"), "counts",
                    f"cannot parse {term.strip()!r} in {text!r}, expected 'QUALITY COUNT'",
                )
            quality, count = match.group(1).upper(), int(match.group(2))
            if quality in counts:
                raise MixError(kwargs.get("source", "mix"), f"counts.{quality}", f"given twice in {text!r}")
            counts[quality] = count
        return cls(name=name or text, suite=suite, counts=counts, **kwargs)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], *, source: str = "conf/dataset") -> MixSpec:
        """Build from a ``conf/dataset/*.yaml`` mapping (``name``, ``suite``, ``counts``, ...)."""
        allowed = {"name", "suite", "counts", "rule", "seed", "overrides"}
        unknown = set(cfg) - allowed
        if unknown:
            raise MixError(source, sorted(unknown)[0], f"unknown key, expected only {sorted(allowed)}")
        for key in ("name", "suite", "counts"):
            if key not in cfg:
                raise MixError(source, key, "missing")
        if not isinstance(cfg["counts"], Mapping):
            raise MixError(source, "counts", f"got {cfg['counts']!r}, expected a mapping like {{MR: 5, ME: 5}}")
        return cls(
            name=str(cfg["name"]),
            suite=str(cfg["suite"]),
            counts={str(q): c for q, c in cfg["counts"].items()},
            rule=str(cfg.get("rule", "ordered")),
            seed=int(cfg.get("seed", 0)),
            overrides={str(t): str(q) for t, q in (cfg.get("overrides") or {}).items()},
            source=source,
        )

    def assign(self, tasks: Sequence[str]) -> dict[str, str]:
        """``{task: quality}`` for ``tasks`` (in their order), following the documented rule."""
        total = sum(self.counts.values())
        if total != len(tasks):
            raise MixError(
                self.source, "counts",
                f"{self.label} adds up to {total}, expected {len(tasks)} (the number of tasks in {self.suite})",
            )
        for task in self.overrides:
            if task not in tasks:
                raise MixError(self.source, f"overrides.{task}", f"unknown task, expected one of {list(tasks)}")
        remaining = dict(self.counts)
        for task, quality in self.overrides.items():
            remaining[quality] -= 1
            if remaining[quality] < 0:
                raise MixError(
                    self.source, f"overrides.{task}",
                    f"more tasks pinned to {quality} than counts.{quality}={self.counts[quality]}",
                )
        free = [t for t in tasks if t not in self.overrides]
        if self.rule == "shuffled":
            free = [free[i] for i in np.random.default_rng(self.seed).permutation(len(free))]
        fill = [q for q, c in remaining.items() for _ in range(c)]
        chosen = dict(zip(free, fill, strict=True)) | self.overrides
        return {task: chosen[task] for task in tasks}
