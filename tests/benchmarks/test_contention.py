"""The contention benchmark runs (tiny sizes) and writes its table and JSON; it asserts no speed."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_benchmark_prints_its_table_and_writes_json(tmp_path):
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "contention.py"), "--batches", "32", "--rounds", "2", "--seconds",
         "0.1", "--spin-counts", "50", "--output-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    (result,) = tmp_path.glob("contention-*.json")
    report = json.loads(result.read_text())
    assert [(r["batch"], r["scenario"]) for r in report["rows"]] == [
        (32, "alone"), (32, "pair"), (32, "pair_launcher"), (32, "beside_collection")]
    for row in report["rows"]:
        for setting in ("spin", "package", "spin50"):
            cell = row[setting]
            assert len(cell["rounds"]) == 2 and cell["updates_per_s"] > 0
            alone = next(r for r in report["rows"] if r["scenario"] == "alone")[setting]["updates_per_s"]
            assert cell["of_alone"] == cell["updates_per_s"] / alone
    assert report["settings"] == {"spin": {"GOMP_SPINCOUNT": "300000"}, "package": {"OMP_WAIT_POLICY": "PASSIVE"},
                                  "spin50": {"GOMP_SPINCOUNT": "50"}}
    assert report["command"].endswith("--spin-counts 50 --output-dir " + str(tmp_path))
    assert "| 32 | beside_collection |" in done.stdout


def test_a_negative_spin_count_is_refused_before_any_worker_starts(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "contention.py"), "--spin-counts", "300", "-1",
                           "--output-dir", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "--spin-counts: got [300, -1], expected counts >= 0" in done.stderr
    assert not list(tmp_path.iterdir())
