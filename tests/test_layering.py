"""The library's arrows point one way: it never reaches the collection app or Stable-Baselines3, and a light
command does not load the heavy stages."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


@pytest.mark.parametrize("path", sorted((ROOT / "srtd_torchrl").rglob("*.py")), ids=lambda p: str(p.relative_to(ROOT)))
def test_the_library_imports_neither_the_collection_app_nor_stable_baselines3(path):
    bad = {m for m in imported_modules(path) if m.split(".")[0] in ("data_collection", "stable_baselines3")}
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_the_trainer_does_not_import_the_evaluation_stage():
    assert not {m for m in imported_modules(ROOT / "srtd_torchrl/trainers/offline.py")
                if m.startswith("srtd_torchrl.evaluation")}


def test_summarizing_loads_neither_torch_nor_the_environments():
    code = ("import sys, srtd_torchrl.evaluation.summarize; "
            "print(sorted(m for m in ('torch', 'torchrl', 'metaworld', 'mujoco') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_package_still_exports_every_name_on_first_use():
    import srtd_torchrl

    for name in srtd_torchrl.__all__:
        assert getattr(srtd_torchrl, name) is not None, name
    with pytest.raises(AttributeError, match="has no attribute 'Nope'"):
        srtd_torchrl.Nope  # noqa: B018
