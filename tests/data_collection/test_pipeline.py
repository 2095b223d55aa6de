"""srtd-run end to end at smoke scale: collects what the mix needs, trains, evaluates."""

import json

import pytest
from hydra import compose, initialize_config_module

from data_collection.pipeline import run_pipeline
from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.data import DatasetStore
from srtd_torchrl.errors import SrtdError


def test_pipeline_collects_only_the_mix_and_reuses_it(tmp_path, capsys):
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose("run", overrides=[f"data_root={tmp_path / 'data'}", "scale=smoke", "behavior=scripted",
                                        "dataset=mr7_me3", "method.agent.hidden=[32,32]", "logger=none"])
    results = run_pipeline(cfg, tmp_path / "run")
    store = DatasetStore(tmp_path / "data")
    qualities = {(e.task, e.quality) for e in store.entries()}
    assert len(qualities) == 10 and {q for _, q in qualities} == {"MR", "ME"}
    recorded = json.loads((tmp_path / "run/results.json").read_text())
    assert recorded["behavior_sources"] == ["scripted"]
    checksums = {(e.task, e.quality): e.metadata.checksum for e in store.entries()}
    assert recorded["datasets"] == [{"task": d["task"], "quality": d["quality"], "behavior_source": "scripted",
                                     "checksum": checksums[d["task"], d["quality"]]} for d in recorded["datasets"]]
    assert {(d["task"], d["quality"]) for d in recorded["datasets"]} == qualities
    assert results["updates"] == 30
    out = capsys.readouterr().out
    assert "mean" in out and "behaviour source: scripted, scale: smoke" in out
    assert f"data:    {(tmp_path / 'data').resolve()}" in out and f"run:     {(tmp_path / 'run').resolve()}" in out
    summary = tmp_path / "run" / "summary.md"
    assert f"summary: {summary.resolve()}" in out and "at any step" in summary.read_text()
    stamp = [(e.path / "dataset.json").stat().st_mtime_ns for e in store.entries()]
    run_pipeline(cfg, tmp_path / "again")
    assert stamp == [(e.path / "dataset.json").stat().st_mtime_ns for e in store.entries()]


def test_drone_pipeline_reports_normalized_return(tmp_path):
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose("run", overrides=[f"data_root={tmp_path / 'data'}", "scale=smoke", "behavior=scripted",
                                        "env=drone", "dataset=drone_mr2_rp2_me2", "method.agent.hidden=[32,32]",
                                        "logger=none"])
    results = run_pipeline(cfg, tmp_path / "run")
    assert results["suite"] == "drone" and len(results["per_task"]) == 6
    headline = results["headline"]
    assert headline["metric"] == "normalized_return"
    assert set(headline["per_task"]) | set(headline["not_normalized"]) == set(results["per_task"])
    store = DatasetStore(tmp_path / "data")
    for entry in store.entries():
        best = entry.metadata.extra["best_online_return"]
        task = results["per_task"][entry.task]
        if best > 0:
            assert headline["per_task"][entry.task] == pytest.approx(100 * task["mean_return"] / best)
        else:
            assert entry.task in headline["not_normalized"]
    assert headline["per_task"], "at least one task should be normalizable"


def test_a_bad_training_value_fails_before_the_collection(tmp_path):
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose("run", overrides=[f"data_root={tmp_path / 'data'}", "scale=smoke", "behavior=scripted",
                                        "method.agent.loss.alpha=abc"])
    with pytest.raises(SrtdError, match=r"^conf/method/td3bc.yaml: agent.loss.alpha: got 'abc', expected a number >= 0$"):
        run_pipeline(cfg, tmp_path / "run")
    assert not (tmp_path / "data").exists()
