"""Package exports that import their module on first use (PEP 562), so a light command stays light.

``srtd-summarize`` needs numpy and JSON, not PyTorch: with eager ``__init__`` files, importing
``srtd_torchrl.evaluation.summarize`` loaded every stage of the package first.

Example:
    >>> __getattr__, __dir__ = lazy_exports("mypackage", {"Thing": "json"})
    >>> __dir__()
    ['Thing']
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(package: str, exports: dict[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``: each name in ``exports`` comes from its module on first access."""

    def __getattr__(name: str) -> Any:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(exports[name]), name)

    def __dir__() -> list[str]:
        return sorted(exports)

    return __getattr__, __dir__
