"""The Numba blocks give the package's row blocks' values and gradients, and the benchmark writes its JSON;
no speed is asserted. Numba is not a dependency: without it these skip."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("members", [1, 2])
def test_the_numba_blocks_match_the_package_s_and_the_benchmark_writes_its_report(tmp_path, members):
    pytest.importorskip("numba")
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "nogil_blocks.py"), "--rounds", "2", "--seconds", "0.05",
         "--members", str(members), "--output-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "| Numba nogil, buffers made once |" in done.stdout and "| numpy calls in Python loops" in done.stdout
    (result,) = tmp_path.glob("nogil-blocks-*.json")
    report = json.loads(result.read_text())
    assert report["command"].startswith("python benchmarks/nogil_blocks.py --rounds 2 ")
    assert report["members"] == members and all(len(v) == 2 for v in report["ms_per_step"].values())
    assert len(report["ms_per_step"]) == 3
    assert max(d for way in report["largest_differences"].values() for d in way.values()) < 1e-4  # refused beyond
