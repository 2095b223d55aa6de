"""The env benchmark runs (few steps) and writes its table and JSON; it asserts no speed."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_benchmark_prints_every_task_and_writes_json(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "env_steps.py"), "--steps", "20",
                           "--eval-episodes", "1", "--thread-rounds", "2", "--output-dir", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    (result,) = tmp_path.glob("env_steps-*.json")
    report = json.loads(result.read_text())
    assert [r["suite"] for r in report["rows"]] == ["mt10"] * 10 + ["drone"] * 6
    assert all(r["steps_per_s"] > 0 and f"| {r['task']} |" in done.stdout for r in report["rows"])
    assert report["mt10_eval_seconds"] > 0 and set(report["mt10_configuration_seconds"]) == {"drawn_s", "read_s"}
    assert "MT10's configurations: drawn" in done.stdout
    assert set(report["mt10_construction_seconds"]) == {"metaworld_s", "first_copy_s", "copy_s"}
    assert "MT10's envs, one per task: Meta-World's way" in done.stdout
    by_threads = report["mt10_actor_eval_seconds_by_threads"]
    assert "1" in by_threads and all(len(v) == 2 and min(v) > 0 for v in by_threads.values())
    assert "| 1 PyTorch thread |" in done.stdout
