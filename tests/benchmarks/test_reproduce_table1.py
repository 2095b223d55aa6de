"""reproduce_table1.py: the table from a sweep's results (fast), and the whole script end to end (slow)."""

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from srtd_torchrl.errors import SrtdError
from tests.train_fixtures import synthetic_mt10_store

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import reproduce_table1  # noqa: E402


def fake_sweep(folder: Path, cells: dict[tuple[str, str, int], tuple[int, float]], **settings) -> Path:
    """One results.json per (method, mix, seed): (updates, success), as a command with ``options(**settings)`` and
    ``--updates`` of that run would have trained it."""
    for i, ((method, mix, seed), (updates, success)) in enumerate(cells.items()):
        run = folder / f"{i}{settings}"
        run.mkdir(parents=True)
        args = options(updates=updates, **settings)
        cfg = reproduce_table1.job_config(args, method, mix, seed)
        (run / "results.json").write_text(json.dumps({"behavior_sources": [args.behavior],
            "method": method, "mix": {"name": mix, "label": reproduce_table1.named_mix(mix).label}, "seed": seed,
            "updates": updates, "mean_success_last": success, "per_task": {"reach-v3": {"success_last": success}},
            "config": OmegaConf.to_container(cfg, resolve=True), "train_wall_time_s": 60.0}))
    return folder


def options(**changes):
    base = dict(methods=["td3bc", "srtd"], mixes=["me10", "mr10"], seeds=[0, 1], updates=800, embedding_epochs=1,
                scale="small", behavior="scripted", data_root=Path("data"), train_overrides=[])
    return argparse.Namespace(**(base | changes))


def test_cells_sit_beside_the_papers_in_its_order_and_other_budgets_are_left_out(tmp_path):
    sweep = fake_sweep(tmp_path / "sweep", {
        ("td3bc", "me10", 0): (800, 0.1), ("td3bc", "me10", 1): (800, 0.3),
        ("td3bc", "me10", 2): (800, 0.9),  # a seed not asked for
        ("td3bc", "mr10", 0): (1500, 0.5),  # another budget
        ("srtd", "me10", 0): (800, 0.2), ("srtd", "me10", 1): (800, 0.2),
    })
    report = reproduce_table1.table(sweep, options(), wall_s=120.0)
    me10, mr10 = report["rows"]
    assert (me10["mix"], mr10["mix"]) == ("me10", "mr10") and report["runs"] == 4 and report["left_out"] == 1
    assert me10["cells"]["td3bc"]["measured"]["mean"] == pytest.approx(20.0)
    assert me10["cells"]["td3bc"]["paper"] == [23.93, 3.99] and me10["cells"]["srtd"]["paper"] == [46.60, 3.11]
    assert mr10["cells"]["td3bc"]["measured"] is None
    text = reproduce_table1.markdown(report)
    assert "| MR RP ME | td3bc | srtd |" in text and "| MR 10 | not run (19.73 ± 2.71) |" in text
    assert "| ME 10 | 20.00 ± " in text and "4 runs (4 min of agent training summed over runs)" in text
    assert "Left out: 1 runs of these methods, mixes and seeds trained under other settings" in text
    reproduce_table1.bar_chart(report, tmp_path / "table1.png")
    assert (tmp_path / "table1.png").stat().st_size > 1000


def test_a_sweep_folder_s_jobs_of_other_settings_or_data_stay_out_of_the_table(tmp_path):
    asked = {("td3bc", "me10", 0): (800, 0.1), ("td3bc", "me10", 1): (800, 0.3)}
    sweep = fake_sweep(tmp_path / "sweep", asked)
    fake_sweep(sweep, {("srtd", "me10", 0): (800, 0.9)}, embedding_epochs=3)  # an earlier command's job
    fake_sweep(sweep, {("td3bc", "me10", 0): (800, 0.9)}, train_overrides=["method.agent.loss.alpha=9.0"])
    report = reproduce_table1.table(sweep, options(), wall_s=1.0)
    assert report["runs"] == 2 and report["left_out"] == 2 and report["behavior_sources"] == ["scripted"]
    assert report["rows"][0]["cells"]["td3bc"]["measured"]["mean"] == pytest.approx(20.0)
    assert report["rows"][0]["cells"]["srtd"]["measured"] is None
    assert "; scripted data at scale=small" in reproduce_table1.markdown(report)


def test_runs_of_one_mix_on_two_stores_stop_the_table(tmp_path):
    sweep = fake_sweep(tmp_path / "sweep", {("td3bc", "me10", 0): (800, 0.1), ("td3bc", "me10", 1): (800, 0.3)})
    sac = sweep / "1{}" / "results.json"  # the same job of a second store (another --data-root, one --out)
    sac.write_text(json.dumps({**json.loads(sac.read_text()), "behavior_sources": ["sac"]}))
    with pytest.raises(SrtdError, match=r"1\{\}/results.json: behavior_sources: trained on other data than "
                                        r".*0\{\}/results.json \(\['scripted'\] against \['sac'\]\)"):
        reproduce_table1.table(sweep, options(), wall_s=1.0)
    (sweep / "0{}" / "results.json").unlink()
    assert reproduce_table1.table(sweep, options(), wall_s=1.0)["behavior_sources"] == ["sac"]


@pytest.mark.parametrize(("extra", "message"), [
    (["--train-overrides", "method.agent.loss.alpha=abc"], "conf/method/td3bc.yaml: agent.loss.alpha: got 'abc', expected"),
    (["--methods", "td3bcc"], "Could not find 'method/td3bcc'"),
    (["--mixes", "me11"], "Could not find 'dataset/me11'"),
    (["--seeds", "-1", "0"], "conf/train.yaml: seed: got -1, expected an integer >= 0"),
    (["--collect-overrides", "scale.sac.total_steps=0"], "sac.total_steps: got 0, expected an integer >= 1"),
])
def test_a_bad_job_fails_before_the_collection_starts(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as exited:
        reproduce_table1.main(["--out", str(tmp_path / "out"), *extra])
    err = capsys.readouterr().err
    assert exited.value.code == 2 and err.startswith("reproduce_table1: error: ") and message in err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_a_tiny_sweep_gives_a_table1_shaped_table_beside_the_paper(tmp_path):
    store = synthetic_mt10_store(tmp_path / "data", mix="me10")
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "reproduce_table1.py"), "--out", str(tmp_path / "out"),
         "--data-root", str(store.root), "--skip-collect", "--scale", "smoke", "--methods", "td3bc",
         "--mixes", "me10", "--seeds", "0", "1", "--updates", "10", "--launcher", "basic",
         "--results-dir", str(tmp_path / "results"), "--train-overrides", "env.max_episode_steps=10",
         "method.agent.hidden=[32,32]", "scale.train.eval_episodes=1", "scale.train.eval_every=0"],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    table = (tmp_path / "out" / "table1.md").read_text()
    assert "| MR RP ME | td3bc |" in table and "| ME 10 |" in table and "(23.93 ± 3.99)" in table
    assert "; synthetic data at scale=smoke" in table  # the source the runs recorded, not --behavior's default
    report = json.loads((tmp_path / "out" / "table1.json").read_text())
    cell = report["rows"][0]["cells"]["td3bc"]
    assert cell["measured"]["n"] == 2 and cell["paper"] == [23.93, 3.99] and report["runs"] == 2
    assert (tmp_path / "out" / "table1.png").stat().st_size > 1000
    assert sorted(p.suffix for p in (tmp_path / "results").iterdir()) == [".json", ".md", ".png"]
    assert len(list((tmp_path / "out" / "sweep").rglob("results.json"))) == 2


GRANDCHILD = """
import subprocess, sys, time
worker = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])  # as a launcher's worker
open(sys.argv[1], "w").write(str(worker.pid))
time.sleep(60)
"""


def test_stopping_the_script_stops_the_workers_of_the_command_it_runs(tmp_path):
    pid_file = tmp_path / "worker.pid"
    script = (f"import signal, sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); import reproduce_table1; "
              "signal.signal(signal.SIGTERM, lambda *_: sys.exit(143)); "
              f"reproduce_table1.run([sys.executable, '-c', {GRANDCHILD!r}, {str(pid_file)!r}])")
    parent = subprocess.Popen([sys.executable, "-c", script])
    for _ in range(200):
        if pid_file.exists() and pid_file.read_text():
            break
        time.sleep(0.05)
    worker = int(pid_file.read_text())
    parent.send_signal(signal.SIGTERM)
    assert parent.wait(timeout=20) == 143
    for _ in range(100):
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    pytest.fail(f"worker {worker} outlived the stopped script")
