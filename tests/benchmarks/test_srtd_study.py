"""srtd_study.py: the study's table from finished runs (fast), and a tiny study end to end (slow)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.train_fixtures import synthetic_mt10_store

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import srtd_study  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from srtd_torchrl.evaluation.summarize import data_name  # noqa: E402
from srtd_torchrl.train import updates_for  # noqa: E402

TASKS = [f"task-{i}" for i in range(10)]


SCRIPTED = [{"task": task, "quality": "ME", "behavior_source": "scripted", "checksum": f"sha256:{task}"}
            for task in TASKS]


def fake_run(out: Path, mix: str, cell: str, seed: int, per_task: list[float], source: str = "a",
             study: tuple[str, ...] = (), datasets: list[dict[str, str]] = SCRIPTED, **extra) -> None:
    """A finished run as ``srtd-train`` leaves it for the study command ``--out out *study``: its config is the
    one that command composes, trained to its budget on ``datasets``."""
    args = srtd_study.parse_args(["--out", str(out), *study])
    cfg = srtd_study.run_config(args, mix, cell, seed)
    folder = srtd_study.run_dir(out, mix, cell, seed)
    folder.mkdir(parents=True)
    diagnostics = (None if cfg.method.conditioning == "one_hot"
                   else {"task_probe_accuracy": {"z": 0.5}, "copycat_r2": 0.2})
    (folder / "results.json").write_text(json.dumps({
        "seed": seed, "train_wall_time_s": 30.0, "embedding_diagnostics": diagnostics, "source": source,
        "updates": updates_for(cfg), "config": OmegaConf.to_container(cfg, resolve=True), "datasets": datasets,
        "behavior_sources": sorted({d["behavior_source"] for d in datasets}),
        "headline": {"metric": "success_last", "value": float(np.mean(per_task)),
                     "per_task": dict(zip(TASKS, per_task, strict=True))},
        "per_task": {task: {"success_last": v / 100, "success_any": min(1.0, v / 50), "mean_return": v / 1000}
                     for task, v in zip(TASKS, per_task, strict=True)}, **extra}))


def test_the_table_gives_mean_iqm_and_the_probability_of_improvement(tmp_path, capsys):
    for seed in range(3):
        fake_run(tmp_path, "me10", "td3bc", seed, [10.0 * seed] * 10)
        fake_run(tmp_path, "me10", "srtd_e30", seed, [90.0] * 10)
    fake_run(tmp_path, "me10", "srtd_e3", 0, [10.0] * 10)  # one seed of three
    fake_run(tmp_path, "me10", "srtd_e3", 1, [30.0] * 10, source="b")  # other code
    mean_z = "srtd_e30+norm_global+episode_mean_z"  # its context is made from z: its own probes beside z's
    for seed, own in ((0, 0.6), (1, 0.8)):
        fake_run(tmp_path, "me10", mean_z, seed, [50.0] * 10,
                 context_diagnostics={"task_probe_accuracy": {"z": 0.75}, "copycat_r2": 0.03},
                 online_embedding={"mean_nearest_is_own": own})
    srtd_study.main(["--out", str(tmp_path), "--cells", "td3bc", "srtd_e30", "srtd_e3", mean_z, "--skip-train",
                     "--reps", "200", "--name", "t", "--behavior", "scripted, rho 0.9"])
    report = json.loads((tmp_path / "t.json").read_text())
    cells = report["rows"][0]["cells"]
    assert cells["td3bc"]["mean"] == pytest.approx(10.0) and cells["td3bc"]["seeds"] == [0, 1, 2]
    assert cells["srtd_e30"]["iqm"] == pytest.approx(0.9) and cells["srtd_e30"]["p_improvement"] == 1.0
    assert cells["srtd_e30"]["diagnostics"] == pytest.approx({"probe_z": 0.5, "copycat_r2": 0.2, "probe_context": 0.5,
                                                              "copycat_context": 0.2, "online_own": None})  # z is its context
    assert cells[mean_z]["diagnostics"] == pytest.approx({"probe_z": 0.5, "copycat_r2": 0.2, "probe_context": 0.75,
                                                          "copycat_context": 0.03, "online_own": 0.7})
    assert cells["td3bc"]["diagnostics"] is None
    assert cells["srtd_e3"]["seeds"] == [0, 1] and "p_improvement" in cells["srtd_e3"]
    assert cells["srtd_e3"]["sources"] == ["a", "b"] and cells["td3bc"]["sources"] == ["a"]
    assert cells["td3bc"]["embedding_epochs"] is None and cells["srtd_e30"]["embedding_epochs"] == 30
    text = (tmp_path / "t.md").read_text()
    assert "| srtd_e30 | 90.0 ± 0.0 | 3 | 90.0 [90.0, 90.0] | 1.00 [1.00, 1.00] | 50% | 0.20 | 50% | 0.20 |  |" in text
    assert f"| {mean_z} | 50.0 ± 0.0 | 2 |" in text and "| 50% | 0.20 | 75% | 0.03 | 70% |" in text
    assert "| td3bc | 10.0 ± 24.8 | 3 | 10.0 [5.0, 14.4] |  |  |  |  |  |  |" in text  # one-hot: no z
    assert "Command: `python benchmarks/srtd_study.py --out" in text
    assert f"Success rates, not timings: {report['jobs']} runs at a time shared the cores." in text
    assert "1 run at a time" in srtd_study.markdown({**report, "jobs": 1})
    assert "--behavior 'scripted, rho 0.9'" in text  # a command that reruns as printed
    assert "at the last step; scripted data (scripted, rho 0.9) at scale=small, 10000 agent updates" in text
    assert f"Per seed: td3bc 0, 10, 20; srtd_e30 90, 90, 90; srtd_e3 10, 30; {mean_z} 50, 50." in text
    assert "Trained by more than one version of the package's source: srtd_e3." in text


def test_where_every_success_is_0_the_table_can_score_the_return(tmp_path):
    for seed in range(3):
        fake_run(tmp_path, "rp10", "td3bc", seed, [0.0] * 9 + [10.0 * seed])
        fake_run(tmp_path, "rp10", "srtd_e30", seed, [0.0] * 9 + [20.0])
    table = ["--out", str(tmp_path), "--mixes", "rp10", "--cells", "td3bc", "srtd_e30", "--skip-train", "--reps", "50"]
    srtd_study.main([*table, "--metric", "mean_return", "--name", "return"])
    report = json.loads((tmp_path / "return.json").read_text())
    cells = report["rows"][0]["cells"]
    assert report["metric"] == "mean_return" and cells["td3bc"]["values"] == pytest.approx([0.0, 0.001, 0.002])
    assert cells["srtd_e30"]["mean"] == pytest.approx(0.002) and cells["srtd_e30"]["iqm"] == pytest.approx(0.0)
    text = (tmp_path / "return.md").read_text()
    assert text.startswith("SRTD study: MT10 mean evaluation return (the reward transform's scale); scripted data")
    assert "| srtd_e30 | 0.002 ± 0.000 | 3 | 0.000 [0.000, 0.000] |" in text
    srtd_study.main([*table, "--metric", "success_any", "--name", "any"])
    any_step = json.loads((tmp_path / "any.json").read_text())["rows"][0]["cells"]
    assert any_step["td3bc"]["values"] == pytest.approx([0.0, 2.0, 4.0])  # 20% and 40% on one task of ten
    assert "MT10 success rate (%) at any step" in (tmp_path / "any.md").read_text()


def test_a_cells_intervals_do_not_depend_on_the_cells_beside_it():
    rng = np.random.default_rng(0)
    scores = {cell: rng.uniform(size=(5, 10)) for cell in ("base", "a", "b")}
    alone = srtd_study.rliable_estimates({"base": scores["base"], "a": scores["a"]}, "base", reps=200)
    beside = srtd_study.rliable_estimates({"b": scores["b"], "base": scores["base"], "a": scores["a"]}, "base", reps=200)
    assert alone["a"] == beside["a"] and alone["base"] == beside["base"]
    assert beside["a"]["iqm_ci"] != beside["b"]["iqm_ci"] and "p_improvement" not in beside["base"]


def test_runs_trained_to_the_budget_are_skipped_and_each_job_gets_its_share_of_the_cores(tmp_path, monkeypatch):
    study = ("--updates", "100", "--scale", "smoke")
    fake_run(tmp_path, "me10", "td3bc", 0, [0.0] * 10, study=study)
    fake_run(tmp_path, "me10", "td3bc", 1, [0.0] * 10, study=("--updates", "50", "--scale", "smoke"))  # shorter
    calls = []
    monkeypatch.setattr(srtd_study.subprocess, "call", lambda cmd, **kw: calls.append((cmd, kw["env"])) or 0)
    monkeypatch.setattr(srtd_study, "usable_cores", lambda: 4)
    args = srtd_study.parse_args(["--out", str(tmp_path), "--data-root", str(tmp_path / "data"), "--jobs", "2",
                                  *study])
    failures = srtd_study.train_all(args, [("me10", "td3bc", 0), ("me10", "td3bc", 1), ("me10", "srtd_e3", 0)])
    assert failures == [] and len(calls) == 2
    assert all(env["OMP_NUM_THREADS"] == "2" for _, env in calls)
    trained = {cmd[cmd.index("-m") + 2:][-1 - len(args.train_overrides)] for cmd, _ in calls}
    assert trained == {f"stage_cache={tmp_path / 'stage_cache'}"}
    dirs = {next(o for o in cmd if o.startswith("hydra.run.dir=")) for cmd, _ in calls}
    assert dirs == {f"hydra.run.dir={tmp_path / 'me10' / 'td3bc' / 'seed1'}",  # trained further, to 100
                    f"hydra.run.dir={tmp_path / 'me10' / 'srtd_e3' / 'seed0'}"}
    assert all("scale.train.updates.default=100" in cmd for cmd, _ in calls)


def test_a_run_this_command_would_not_have_trained_stops_the_table(tmp_path):
    table = ["--cells", "td3bc", "--seeds", "0", "--skip-train", "--reps", "50", "--name", "t"]
    fake_run(tmp_path / "short", "me10", "td3bc", 0, [0.0] * 10, study=("--updates", "5000"))
    with pytest.raises(SystemExit, match=r"short/me10/td3bc/seed0/results.json: key 'updates': the run trained 5000 "
                                         r"updates, this command's cell has 10000; tabulate it with --updates 5000"):
        srtd_study.main(["--out", str(tmp_path / "short"), *table])
    fake_run(tmp_path / "alpha", "me10", "td3bc", 0, [0.0] * 10, study=("--alpha", "2.5"))
    with pytest.raises(SystemExit, match=r"the run is not this command's td3bc \(method.agent.loss.alpha: was 2.5, "
                                         r"now 0.25\)"):
        srtd_study.main(["--out", str(tmp_path / "alpha"), *table])
    srtd_study.main(["--out", str(tmp_path / "alpha"), *table, "--alpha", "2.5"])  # the command that trained it
    assert not (tmp_path / "short" / "t.md").exists() and (tmp_path / "alpha" / "t.md").exists()


def test_a_row_pools_runs_of_one_store_and_its_header_names_their_source(tmp_path):
    sac = [{**d, "behavior_source": "sac", "checksum": "sha256:sac-" + d["task"]} for d in SCRIPTED]
    fake_run(tmp_path, "me10", "td3bc", 0, [0.0] * 10, datasets=sac)
    fake_run(tmp_path, "me10", "td3bc", 1, [10.0] * 10, datasets=sac)
    table = ["--out", str(tmp_path), "--cells", "td3bc", "--skip-train", "--reps", "50", "--seeds", "0", "1"]
    srtd_study.main([*table, "--name", "sac"])
    text = (tmp_path / "sac.md").read_text()
    assert "at the last step; sac data at scale=small" in text and f"**me10** (data {data_name(sac)})" in text
    fake_run(tmp_path, "me10", "td3bc", 2, [0.0] * 10)  # trained before the store was recollected with SAC
    with pytest.raises(SystemExit, match=r"srtd_study: .*seed2/results.json: datasets: trained on other data than "
                                         r".*seed0/results.json \(task-0 ME: was sac data sha256:sac-task-0, now "
                                         r"scripted data sha256:task-0; task-1 ME"):
        srtd_study.main([*table, "2", "--name", "mixed"])
    assert not (tmp_path / "mixed.md").exists()


@pytest.mark.slow
def test_a_tiny_study_trains_then_tabulates(tmp_path):
    store = synthetic_mt10_store(tmp_path / "data", mix="me10")
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "srtd_study.py"), "--out", str(tmp_path / "out"),
         "--data-root", str(store.root), "--scale", "smoke", "--cells", "td3bc", "srtd_e3", "--seeds", "0", "1",
         "--updates", "20", "--eval-every", "10", "--jobs", "2", "--reps", "100", "--name", "tiny",
         "--train-overrides", "method.agent.hidden=[16]", "scale.train.eval_episodes=1", "env.max_episode_steps=10"],
        capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((tmp_path / "out" / "tiny.json").read_text())
    cells = report["rows"][0]["cells"]
    assert cells["td3bc"]["seeds"] == [0, 1] and cells["srtd_e3"]["seeds"] == [0, 1]
    assert cells["srtd_e3"]["diagnostics"]["probe_z"] >= 0.0 and "p_improvement" in cells["srtd_e3"]
    results = json.loads((tmp_path / "out" / "me10" / "srtd_e3" / "seed1" / "results.json").read_text())
    assert results["updates"] == 20 and results["config"]["scale"]["embedding"]["epochs"] == 3


def test_the_bootstrap_intervals_are_seeded(tmp_path):
    for seed in range(3):
        fake_run(tmp_path, "me10", "td3bc", seed, [10.0 * (seed + t % 3) for t in range(10)])
        fake_run(tmp_path, "me10", "srtd_e30", seed, [5.0 * (seed + t % 4) for t in range(10)])
    reports = []
    for name in ("a", "b"):
        srtd_study.main(["--out", str(tmp_path), "--cells", "td3bc", "srtd_e30", "--skip-train", "--reps", "300",
                         "--name", name])
        reports.append(json.loads((tmp_path / f"{name}.json").read_text())["rows"])
    assert reports[0] == reports[1]


def test_runs_that_share_an_embedding_are_queued_a_pool_width_apart():
    order = srtd_study.job_order(["me10"], ["srtd_e30", "srtd_e30+norm_global"], [0, 1, 2], jobs=2)
    assert order == [("me10", "srtd_e30", 0), ("me10", "srtd_e30", 1), ("me10", "srtd_e30+norm_global", 0),
                     ("me10", "srtd_e30+norm_global", 1), ("me10", "srtd_e30", 2), ("me10", "srtd_e30+norm_global", 2)]


@pytest.mark.parametrize("cell", sorted(srtd_study.CELLS))
def test_every_cell_is_a_config_srtd_train_accepts(cell):
    from hydra import compose, initialize_config_module

    from srtd_torchrl.train import check_method_keys

    with initialize_config_module(config_module="conf", version_base="1.3"):
        cfg = compose("train", overrides=["dataset=me10", *srtd_study.CELLS[cell]])
    check_method_keys(cfg.method)
    stages = cfg.method.get("stages") or {}
    if "embedding" in stages:
        from srtd_torchrl.stages import build_stages

        build_stages(cfg.method)  # the stage's settings, checked against its learner's rules
