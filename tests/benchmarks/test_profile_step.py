"""The step profiler runs (tiny sizes), splits the step into products and the rest and writes JSON; no speed is asserted."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from srtd_torchrl.threads import wait_settings

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("method", "threads"), [("td3bc", 2), ("td3bc", 1), ("srtd_pretrain", 2)])
def test_profile_reports_the_products_share_and_the_fraction_of_the_roof(tmp_path, method, threads):
    # TD3+BC at 32 rows: autograd's step on two threads, the by-hand one in row blocks on one
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "profile_step.py"), "--method", method, "--batch", "32",
         "--threads", str(threads), "--updates", "3", "--blocks", "2", "--seconds", "0.05", "--warmup", "1",
         "--output-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "of the roof; products:" in done.stdout and "| op | ms per update |" in done.stdout
    (result,) = tmp_path.glob(f"profile-{method}-*.json")
    report = json.loads(result.read_text())
    assert report["method"] == method and report["batch"] == 32 and len(report["blocks"]) == 2
    assert report["command"].startswith(f"python benchmarks/profile_step.py --method {method} --batch 32 ")
    assert report["openmp_wait"] == wait_settings()
    assert 0 < report["products_ms_per_update"] < report["profiled_ms_per_update"]
    assert ("RowBlockTD3BCGradients" in report["ops"]) == (method == "td3bc" and threads == 1)
    assert report["products_share"] == report["products_ms_per_update"] / report["profiled_ms_per_update"]
    assert report["fraction_of_roof"] == pytest.approx(report["gflops"] / report["roof_gflops"])
    assert report["roof_gflops"] == max(report["fp32_roof_parts"].values())  # throughput.py's CPU roof
    assert {"torch", "numpy"} <= set(report["fp32_roof_parts"])
    assert report["gflops"] == pytest.approx(report["gflop_per_update"] * report["updates_per_s"])
    times = [op["ms_per_update"] for op in report["ops"].values()]
    assert times == sorted(times, reverse=True) and sum(times) == pytest.approx(report["profiled_ms_per_update"])
