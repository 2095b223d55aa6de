import json

import pytest

from srtd_torchrl.errors import SrtdError
from srtd_torchrl.evaluation.summarize import data_name, main, summarize


def write_result(root, method, mix, seed, success):
    folder = root / method / mix / f"seed{seed}"
    folder.mkdir(parents=True)
    (folder / "results.json").write_text(json.dumps({
        "method": method, "mix": {"name": mix, "label": mix.upper()}, "seed": seed, "suite": "mt10",
        "mean_success_last": success, "per_task": {"a": {"success_last": success}, "b": {"success_last": success}},
    }))


def test_table_has_mean_ci_and_seed_count_per_method_and_mix(tmp_path, capsys):
    for seed, value in enumerate([0.20, 0.22, 0.24]):
        write_result(tmp_path, "td3bc", "mr10", seed, value)
        write_result(tmp_path, "srtd", "mr10", seed, value + 0.1)
    write_result(tmp_path, "td3bc", "me10", 0, 0.5)
    main([str(tmp_path)])
    out = capsys.readouterr().out
    assert "| mr10 (MR10) | 32.00 ± 4.97 (n=3) | 22.00 ± 4.97 (n=3) |" in out
    assert "| me10 (ME10) |  | 50.00 ± n/a (n=1) |" in out
    assert (tmp_path / "summary.md").read_text() == out.rstrip("\n") + "\n"
    assert (tmp_path / "summary.csv").read_text().splitlines()[0].startswith("mix,method,n,mean_success")


def test_malformed_or_missing_results_are_named(tmp_path):
    with pytest.raises(SrtdError, match="none found"):
        summarize(tmp_path)
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "results.json").write_text('{"method": "td3bc"}')
    with pytest.raises(SrtdError, match="x/results.json: mix: missing"):
        summarize(tmp_path)


def test_method_labels_split_a_sweep_over_method_options(tmp_path):
    for n, value in ((2, 0.1), (8, 0.3)):
        folder = tmp_path / f"n{n}"
        folder.mkdir()
        (folder / "results.json").write_text(json.dumps({
            "method": "srtd", "method_label": f"srtd[n={n}]", "mix": {"name": "mr10", "label": "MR 10"}, "seed": 0,
            "mean_success_last": value, "per_task": {"a": {"success_last": value}}}))
    text = summarize(tmp_path)
    assert "| mix | srtd[n=2] | srtd[n=8] |" in text


def write_run(root, name, *, seed, updates=30, batch=32, success=0.5, **extra):
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "results.json").write_text(json.dumps({
        "method": "td3bc", "mix": {"name": "mr10", "label": "MR 10"}, "seed": seed, "updates": updates,
        "mean_success_last": success, "per_task": {"a": {"success_last": success}},
        "config": {"seed": seed, "threads": 1, "data_root": f"data{seed}", "logger": {"backend": "csv"},
                   "scale": {"train": {"batch_size": batch, "updates": {"default": updates}}}}, **extra}))


def test_runs_on_two_stores_under_one_mix_get_a_column_each(tmp_path):
    def datasets(source):
        return [{"task": t, "quality": "MR", "behavior_source": source, "checksum": f"sha256:{source}-{t}"}
                for t in ("reach-v3", "push-v3")]

    write_run(tmp_path, "a", seed=0, success=0.2, datasets=datasets("scripted"))
    write_run(tmp_path, "b", seed=1, success=0.4, datasets=datasets("scripted"))  # one store: one cell
    write_run(tmp_path, "c", seed=0, success=0.9, datasets=datasets("sac"))  # recollected with SAC
    text = summarize(tmp_path)
    scripted, sac = data_name(datasets("scripted")), data_name(datasets("sac"))
    assert scripted.startswith("scripted ") and sac.startswith("sac ") and len(sac) == len("sac ") + 8
    assert f"| mix | td3bc{{data={sac}}} | td3bc{{data={scripted}}} |" in text
    assert "| mr10 (MR 10) | 90.00 ± n/a (n=1) | 30.00 ± 127.06 (n=2) |" in text


def test_a_cell_pools_only_runs_that_differ_in_their_seed(tmp_path):
    write_run(tmp_path, "a", seed=0, success=0.2)
    write_run(tmp_path, "b", seed=1, success=0.4)  # another seed, store and threads: the same cell
    write_run(tmp_path, "c", seed=0, batch=64, success=0.9)
    write_run(tmp_path, "d", seed=0, updates=400, batch=64, success=0.7)
    text = summarize(tmp_path)
    header = "| mix | td3bc{scale.train.batch_size=32, updates=30} | td3bc{scale.train.batch_size=64, updates=30} | " \
             "td3bc{scale.train.batch_size=64, updates=400} |"
    assert header in text
    assert "| mr10 (MR 10) | 30.00 ± 127.06 (n=2) | 90.00 ± n/a (n=1) | 70.00 ± n/a (n=1) |" in text


def test_a_run_recorded_before_agent_and_stages_pools_with_todays(tmp_path):
    def method(config):
        return {"_target_": "srtd_torchrl.methods.FusedTD3BC", **config}
    # how the products ran (row blocks, the critics' calls) may differ within a cell, in old keys as in new
    for name, seed, recorded in (("old", 0, {"name": "td3bc", "conditioning": "one_hot",
                                             **method({"loss": {"alpha": 0.25, "chunk_rows": 1024}})}),
                                 ("new", 1, {"name": "td3bc", "conditioning": "one_hot", "stages": {},
                                             "agent": method({"row_blocks": True,
                                                              "loss": {"alpha": 0.25, "chunk_rows": 4096}})}),
                                 ("other", 2, {"name": "td3bc", "conditioning": "one_hot", "stages": {},
                                               "agent": method({"loss": {"alpha": 2.5}})})):
        write_run(tmp_path, name, seed=seed, success=0.1 * (seed + 1))
        result = json.loads((tmp_path / name / "results.json").read_text())
        result["config"]["method"] = recorded
        (tmp_path / name / "results.json").write_text(json.dumps(result))
    text = summarize(tmp_path)
    assert "| mix | td3bc{method.agent.loss.alpha=0.25} | td3bc{method.agent.loss.alpha=2.5} |" in text
    assert "| mr10 (MR 10) | 15.00 ± 63.53 (n=2) | 30.00 ± n/a (n=1) |" in text


def test_run_folders_without_results_are_listed(tmp_path):
    write_run(tmp_path, "done", seed=0)
    (tmp_path / "failed" / ".hydra").mkdir(parents=True)
    (tmp_path / "unfinished").mkdir()
    (tmp_path / "unfinished" / "run.json").write_text("{}")
    text = summarize(tmp_path)
    assert text.endswith("2 run folder(s) without results.json (failed or unfinished; not in the tables):\n"
                         "- failed\n- unfinished\n")
    assert "(n=1)" in text


@pytest.mark.parametrize("key, value, expected", [
    ("mix", "mr10", "an object with the strings name and label"),
    ("per_task", [1, 2], "an object of tasks, each with a number success_last"),
    ("mean_success_last", "x", "a number"),
    ("seed", True, "an integer"),
    ("headline", {"value": "high"}, "an object with a number value and per_task numbers"),
])
def test_a_results_file_of_another_shape_is_named_with_its_key(tmp_path, key, value, expected):
    write_result(tmp_path, "td3bc", "mr10", 0, 0.5)
    path = tmp_path / "td3bc" / "mr10" / "seed0" / "results.json"
    result = json.loads(path.read_text())
    path.write_text(json.dumps(result | {key: value}))
    with pytest.raises(SrtdError, match=rf"results.json: {key}: expected {expected}, got "):
        summarize(tmp_path)


def test_a_single_run_shows_both_success_definitions_and_no_interval_it_cannot_have(tmp_path):
    write_run(tmp_path, "a", seed=0, success=0.44)
    path = tmp_path / "a" / "results.json"
    result = json.loads(path.read_text())
    path.write_text(json.dumps(result | {"mean_success_any": 0.57,
                                         "headline": {"metric": "success_last", "value": 44.0, "per_task": {"a": 44.0}}}))
    text = summarize(tmp_path)
    assert "| mr10 (MR 10) | 44.00 ± n/a (n=1) |" in text
    assert "| mr10 (MR 10) | 44.00 [n/a: one run] |" in text
    assert text.split("Success rate (%) at any step (Meta-World's definition)")[1].count("57.00 ± n/a (n=1)") == 1
