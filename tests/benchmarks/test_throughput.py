"""The throughput benchmark runs (tiny sizes) and writes its table and JSON; it asserts no speed."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_benchmark_prints_a_table_and_writes_json(tmp_path):
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "throughput.py"), "--methods", "td3bc", "srtd_pretrain",
         "--updates", "1", "--warmup", "0", "--batch", "32", "--output-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "| td3bc | 32 |" in done.stdout and "1.000x" in done.stdout
    (result,) = tmp_path.glob("throughput-*.json")
    rows = json.loads(result.read_text())["rows"]
    assert [r["method"] for r in rows] == ["td3bc", "srtd_pretrain"] and all(r["updates_per_s"] > 0 for r in rows)
