"""srtd-train end to end on tiny synthetic data: results, bad configs, reproducibility."""

import contextlib
import json
import os
import warnings

import pytest
import torch
from hydra.errors import MissingConfigException

import srtd_torchrl.device as device_module
from srtd_torchrl.conditioning import STEERED_CONDITIONINGS
from srtd_torchrl.device import FlushDenormalWarning, ReducedPrecisionWarning
from srtd_torchrl.embedding.imagination_quality import ImaginationQualityWarning
from srtd_torchrl.errors import DatasetError, MixError, SrtdError
from srtd_torchrl.modules import BodyEnsemble, ObservationNormalizer
from srtd_torchrl.train import build_method, prepare, run_training
from srtd_torchrl.versions import source_fingerprint
from tests.train_fixtures import recorded_mt10_store, synthetic_mt10_store, train_cfg


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


SMALL = {"td3bc": [], "td3bc_torchrl": [], "cql": ["method.agent.loss.num_random=2"], "cql_torchrl": ["method.agent.loss.num_random=2"],
         "pcgrad": [], "pcgrad_torchrl": [],
         "softmod": ["method.agent.body.hidden=32", "method.agent.body.representation=16", "method.agent.loss.num_random=2"],
         "softmod_td3bc": ["method.agent.body.hidden=32", "method.agent.body.representation=16"]}


@pytest.mark.parametrize("method", sorted(SMALL))
def test_smoke_training_writes_complete_results(store, tmp_path, method):
    results = run_training(train_cfg(store.root, f"method={method}", *SMALL[method]), tmp_path, progress=False)
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["method"] == method and on_disk["updates"] == 30 and on_disk["suite"] == "mt10"
    assert set(on_disk["per_task"]) == set(on_disk["mix"]["assignment"]) and len(on_disk["per_task"]) == 10
    for key in ("mean_success_last", "mean_success_any", "wall_time_s", "package_versions", "config", "seed", "scale"):
        assert key in on_disk
    assert all(v == v and abs(v) < 1e6 for v in on_disk["last_losses"].values())  # finite
    assert on_disk["source"] == source_fingerprint() and len(on_disk["source"]) == 64  # which code trained it
    assert [e["updates"] for e in on_disk["evaluations"]] == [20]
    assert results["mix"]["label"] == "MR 5, RP 3, ME 2"
    assert (tmp_path / "logs" / "scalars" / "loss_qvalue.csv").exists()


def test_critic_loss_falls_over_training(store, tmp_path):
    run_training(train_cfg(store.root, "scale.train.updates.default=300", "scale.train.log_every=10",
                           "scale.train.eval_every=0", "method.agent.lr=1e-3"), tmp_path, progress=False)
    rows = [float(r.split(",")[1]) for r in (tmp_path / "logs/scalars/loss_qvalue.csv").read_text().splitlines()]
    assert sum(rows[-5:]) < sum(rows[:5])


def test_same_seed_same_first_losses(store, tmp_path):
    def first_losses(seed):
        setup = prepare(train_cfg(store.root, f"seed={seed}"), tmp_path / str(seed))
        return [float(setup.method.update(setup.buffer.sample())["loss_qvalue"]) for _ in range(3)]

    assert first_losses(3) == first_losses(3) != first_losses(4)


def test_flush_denormal_flushes_subnormal_floats_and_warns_of_threads_started_before(store, tmp_path):
    threads_started_before = (pytest.warns(FlushDenormalWarning, match="conf/train.yaml: flush_denormal=true: 1 of")
                              if torch.get_num_threads() > 1 else contextlib.nullcontext())
    try:  # this process's other compute threads started before, without flushing
        with threads_started_before:
            prepare(train_cfg(store.root, "flush_denormal=true"), tmp_path)
        assert float(torch.tensor([1e-39]) * 2) == 0.0
    finally:
        torch.set_flush_denormal(False)
    assert float(torch.tensor([1e-39]) * 2) > 0.0


def test_matmul_precision_is_set_for_the_run_and_a_bad_one_refused(store, tmp_path):
    try:
        prepare(train_cfg(store.root, "matmul_precision=medium"), tmp_path / "medium")
        assert torch.get_float32_matmul_precision() == "medium"
        prepare(train_cfg(store.root), tmp_path / "default")  # the next run in the same process is float32 again
        assert torch.get_float32_matmul_precision() == "highest"
        with pytest.raises(SrtdError, match="conf/train.yaml: matmul_precision: got 'bf16'"):
            prepare(train_cfg(store.root, "matmul_precision=bf16"), tmp_path / "bad")
    finally:
        torch.set_float32_matmul_precision("highest")


def test_bfloat16_asked_of_a_cpu_without_bfloat16_products_is_warned_of(store, tmp_path, monkeypatch):
    monkeypatch.setattr(device_module, "has_bf16_products", lambda device: False)
    try:
        with pytest.warns(ReducedPrecisionWarning) as caught:
            prepare(train_cfg(store.root, "matmul_precision=medium", "method.agent.precision=bf16"), tmp_path)
    finally:
        torch.set_float32_matmul_precision("highest")
    messages = sorted(": ".join(str(w.message).split(": ")[:2]) for w in caught if w.category is ReducedPrecisionWarning)
    assert messages == ["conf/method/td3bc.yaml: precision=bf16", "conf/train.yaml: matmul_precision=medium"]


def test_bad_configs_fail_before_training(store, tmp_path):
    with pytest.raises(MissingConfigException, match="method/sac"):
        train_cfg(store.root, "method=sac")
    with pytest.raises(MixError, match="datasets: 7 dataset.s. missing"):
        prepare(train_cfg(store.root, "dataset=rp10"), tmp_path)
    with pytest.raises(MixError, match="batch_size: got 100000, expected 1..400"):
        prepare(train_cfg(store.root, "scale.train.batch_size=100000"), tmp_path)
    with pytest.raises(SrtdError, match="max_episode_steps"):
        prepare(train_cfg(store.root, "env.max_episode_steps=50"), tmp_path)
    assert not list(tmp_path.rglob("checkpoint.pt"))


def test_a_custom_loss_target_from_the_command_line(store, tmp_path):
    results = run_training(train_cfg(store.root, "method=td3bc_torchrl",
                                     "method.agent.loss._target_=tests.methods.custom_loss.BCWeightedTD3",
                                     "+method.agent.loss.bc_weight=0.5"), tmp_path, progress=False)
    assert results["config"]["method"]["agent"]["loss"]["_target_"].endswith("BCWeightedTD3")


def test_a_body_target_from_the_command_line_builds_the_fused_critics_from_it(store, tmp_path):
    cfg = train_cfg(store.root, "method=cql", "method.agent.loss.num_random=2",
                    "+method.agent.body._target_=srtd_torchrl.modules.SoftModularBody", "+method.agent.body._partial_=true",
                    "+method.agent.body.hidden=16", "+method.agent.body.representation=8")
    method = build_method(cfg, observation_dim=39, context_dim=10, action_dim=4, normalizer=None)
    assert isinstance(method.loss_module.qvalue_network, BodyEnsemble)
    assert method.loss_module.qvalue_network.module_weight.shape == (2, 3, 4, 16, 16)
    results = run_training(cfg, tmp_path, progress=False)
    assert results["updates"] == 30


@pytest.mark.parametrize("method", ["te", "srtd", "srtd_id", "srtd_hca"])
def test_embedding_methods_run_end_to_end(store, tmp_path, method):
    cfg = train_cfg(store.root, f"method={method}", "method.stages.embedding.skill_hidden=[32]",
                    "method.stages.embedding.task_hidden=[32]")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ImaginationQualityWarning)
        results = run_training(cfg, tmp_path, progress=False)
    # a few embedding updates leave the decoders untrained: SRTD+ID says so, the others imagine nothing
    assert any(w.category is ImaginationQualityWarning for w in caught) == (method == "srtd_id")
    assert results["method"] == method and results["updates"] == 30
    assert (tmp_path / "embedding" / "checkpoint.pt").exists()
    assert results.get("imagined_transitions", 0) == (200 if method == "srtd_id" else 0)  # half of 400 real ones
    assert ("imagination_quality" in results) == (method == "srtd_id")
    assert results["config"]["method"]["conditioning"] == "embedding"
    stage = results["embedding_stage"]  # the stage's budget and its losses over training
    assert stage["epochs"] == 1 and stage["batch_size"] == 32 and stage["updates"] > 0
    assert stage["loss_history"][-1]["updates"] == stage["updates"]
    assert json.loads((tmp_path / "embedding" / "stage.json").read_text())["learner"]["task_hidden"] == [32]
    online = results["online_embedding"]  # where the agent's own z lands: every task, every evaluation step
    assert set(online["per_task"]) == set(results["per_task"]) and 0.0 <= online["mean_nearest_is_own"] <= 1.0
    assert all(v["steps"] == 10 and v["distance"] >= 0 for v in online["per_task"].values())
    report = results["embedding_diagnostics"]  # what z carries of the task, on held-out transitions
    assert set(report["task_probe_accuracy"]) == {"z", "observation", "observation_and_z"} and report["chance"] == 0.1
    assert all(0.0 <= v <= 1.0 for v in report["task_probe_accuracy"].values()) and report["rows"] == 400


@pytest.mark.parametrize(("conditioning", "normalize", "context_dim"),
                         [("one_hot_embedding", "per_task", 10 + 4), ("task_mean_embedding", "global", 4),
                          ("episode_mean_embedding", "global", 4), ("task_elite_embedding", "global", 4),
                          ("one_hot_return_rank_embedding", "per_task", 10 + 1 + 4),
                          ("nearest_elite_embedding", "global", 4)])
def test_the_conditioning_ablations_train_with_their_normalization(store, tmp_path, conditioning, normalize,
                                                                   context_dim):
    cfg = train_cfg(store.root, "method=srtd", f"method.conditioning={conditioning}",
                    f"scale.train.normalize_observations={normalize}", "method.stages.embedding.skill_hidden=[32]",
                    "method.stages.embedding.task_hidden=[32]")
    setup = prepare(cfg, tmp_path / "prepared")
    assert setup.conditioning.dim == context_dim and setup.mix.data["task_context"].shape[1] == context_dim
    normalizers = [m for m in setup.method.modules() if isinstance(m, ObservationNormalizer)]
    assert normalizers and all(m.per_task == (normalize == "per_task") for m in normalizers)
    results = run_training(cfg, tmp_path / "run", progress=False)
    assert results["updates"] == 30 and results["embedding_diagnostics"]["rows"] == 400
    assert results["config"]["scale"]["train"]["normalize_observations"] == normalize
    context = results["context_diagnostics"]  # what the agent's own context carries, beside z's
    assert context["rows"] == 400 and set(context["task_probe_accuracy"]) == {"z", "observation", "observation_and_z"}
    if conditioning in ("episode_mean_embedding", "nearest_elite_embedding"):  # moves within an episode
        assert set(results["online_embedding"]["per_task"]) == set(results["per_task"])
        assert 0.0 <= results["online_embedding"]["mean_nearest_is_own"] <= 1.0
    else:
        assert results["online_embedding"] is None
    if conditioning in STEERED_CONDITIONINGS:  # which episodes each task's online code came from
        assert set(results["elite_codes"]) == set(results["per_task"])
        assert all(chosen["elite_return"] >= chosen["mean_return"] for chosen in results["elite_codes"].values())
    else:
        assert "elite_codes" not in results


@pytest.mark.parametrize(("overrides", "problem"), [
    (["method=td3bc", "method.conditioning=embedding"], "needs an embedding stage this method lacks"),
    (["method=srtd", "scale.train.normalize_observations=per_task"], "'per_task' picks each task's statistics"),
    (["method=srtd_id", "method.conditioning=one_hot_embedding"], "but stage 'imaginary' expects one of \\['embedding'\\]"),
    (["scale.train.normalize_observations=true"], "normalize_observations: got True, expected one of"),
    (["method=cql", "method.conditioning=one_hot_return_rank"], r"cql.yaml: elite_fraction: missing"),
    (["method.conditioning=one_hot_return_rank", "method.elite_fraction=0"], r"td3bc.yaml: elite_fraction: got 0"),
])
def test_a_conditioning_that_does_not_fit_the_method_is_refused_before_any_work(store, tmp_path, overrides, problem):
    with pytest.raises(SrtdError, match=problem):
        prepare(train_cfg(store.root, *overrides), tmp_path)
    assert not (tmp_path / "embedding").exists() and not (tmp_path / "run.json").exists()


def test_a_one_hot_agent_trains_on_return_ranks_and_is_steered_to_its_tasks_elite(store, tmp_path):
    cfg = train_cfg(store.root, "method.conditioning=one_hot_return_rank", "scale.train.normalize_observations=per_task")
    setup = prepare(cfg, tmp_path / "prepared")
    assert setup.conditioning.dim == 10 + 1
    rank = setup.mix.data["task_context"][:, -1]
    assert rank.min() == 0.0 and rank.max() == 1.0
    results = run_training(cfg, tmp_path / "run", progress=False)
    assert set(results["elite_codes"]) == set(results["per_task"]) and "context_diagnostics" not in results
    assert all(chosen["elite_return"] >= chosen["mean_return"] for chosen in results["elite_codes"].values())


def test_evaluating_on_other_configurations_than_the_datas_is_refused(store, tmp_path):
    with pytest.raises(SrtdError, match=r"dataset.json: extra.configurations: 'mt1', but env.configurations is "
                                        r"'benchmark' \(evaluate on the configurations the data was collected on\)"):
        prepare(train_cfg(store.root, "env.configurations=benchmark"), tmp_path)
    assert not (tmp_path / "run.json").exists()


def test_the_agent_does_not_move_the_frozen_task_encoder(store, tmp_path):
    import torch

    cfg = train_cfg(store.root, "method=srtd", "method.stages.embedding.skill_hidden=[32]", "method.stages.embedding.task_hidden=[32]")
    run_training(cfg, tmp_path, progress=False)
    from srtd_torchrl.trainers import load_checkpoint

    embedding = load_checkpoint(tmp_path / "embedding" / "checkpoint.pt")["method"]
    setup = prepare(cfg, tmp_path)  # reloads the finished embedding stage instead of retraining it
    for name, value in setup.conditioning.encoder.state_dict().items():
        assert torch.equal(value, embedding[f"task_encoder.{name}"])
    for _ in range(5):
        setup.method.update(setup.buffer.sample())
    for name, value in setup.conditioning.encoder.state_dict().items():
        assert torch.equal(value, embedding[f"task_encoder.{name}"])


@pytest.mark.parametrize("conditioning", ["embedding", "episode_mean_embedding", "nearest_elite_embedding"])
def test_zero_shot_evaluation_runs_on_a_label_free_context(store, tmp_path, conditioning):
    results = run_training(train_cfg(store.root, "method=te", f"method.conditioning={conditioning}", "zero_shot=mt10",
                                     "method.stages.embedding.task_hidden=[32]"), tmp_path, progress=False)
    assert results["zero_shot"]["suite"] == "mt10" and len(results["zero_shot"]["per_task"]) == 10


def test_zero_shot_evaluation_refuses_a_context_that_needs_task_ids(store, tmp_path):
    with pytest.raises(SrtdError, match="zero_shot: td3bc conditions on one_hot, which needs task ids"):
        prepare(train_cfg(store.root, "zero_shot=mt50"), tmp_path / "x")
    with pytest.raises(SrtdError, match="zero_shot: srtd conditions on task_mean_embedding"):
        prepare(train_cfg(store.root, "method=srtd", "method.conditioning=task_mean_embedding", "zero_shot=mt10"),
                tmp_path / "y")


@pytest.mark.parametrize("value", ["mt51", "[]"])
def test_an_unknown_zero_shot_suite_fails_before_the_embedding_stage(store, tmp_path, value):
    with pytest.raises(SrtdError, match=r"^conf/train.yaml: zero_shot: got .*, expected null or one of \['drone'"):
        prepare(train_cfg(store.root, "method=te", f"zero_shot={value}"), tmp_path)
    assert not (tmp_path / "embedding").exists()


def test_subtrajectory_length_is_one_override(store):
    cfg = train_cfg(store.root, "method=srtd", "method.stages.embedding.n=8")
    assert cfg.method.stages.embedding.n == 8 and cfg.method.name == "srtd" and cfg.method.agent.loss.alpha == 2.5


def test_embedding_maps_are_drawn_for_te_beside_srtd(store, tmp_path):
    from srtd_torchrl.evaluation.embedding_map import main

    runs = []
    for method in ("te", "srtd"):
        run = tmp_path / method
        run_training(train_cfg(store.root, f"method={method}", "method.stages.embedding.skill_hidden=[32]",
                               "method.stages.embedding.task_hidden=[32]"), run, progress=False)
        runs.append(run)
    main([str(r) for r in runs] + ["--output", str(tmp_path / "both.png"), "--samples", "200", "--diagnostics"])
    for path in (runs[0] / "embedding_map.png", runs[1] / "embedding_map.png", tmp_path / "both.png",
                 runs[0] / "embedding_losses.png", runs[1] / "embedding_losses.png"):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for run in runs:  # the command on a finished run gives what the run recorded
        recorded = json.loads((run / "results.json").read_text())["embedding_diagnostics"]
        assert json.loads((run / "embedding_diagnostics.json").read_text()) == recorded
    (runs[1] / "embedding" / "stage.json").unlink()  # a run from before stage.json: rebuilt from its config,
    results_file = runs[1] / "results.json"  # whose method had the layout before agent and stages
    results = json.loads(results_file.read_text())
    stage = {k: v for k, v in results["config"]["method"]["stages"]["embedding"].items() if k != "_target_"}
    results["config"]["method"] = {"name": "srtd", "conditioning": "embedding", "n": stage.pop("n"), "embedding": stage}
    results_file.write_text(json.dumps(results))
    (runs[1] / "embedding_diagnostics.json").unlink()
    main([str(runs[1]), "--samples", "200", "--diagnostics"])
    recorded = json.loads((runs[1] / "results.json").read_text())["embedding_diagnostics"]
    assert json.loads((runs[1] / "embedding_diagnostics.json").read_text()) == recorded


def test_embedding_map_refuses_a_one_hot_run(store, tmp_path, capsys):
    from srtd_torchrl.evaluation.embedding_map import main

    results = run_training(train_cfg(store.root), tmp_path, progress=False)
    assert results["online_embedding"] is None  # and no stage reported anything
    assert not {"embedding_diagnostics", "embedding_stage", "imagined_transitions"} & results.keys()
    with pytest.raises(SystemExit) as exit_:
        main([str(tmp_path)])
    assert exit_.value.code == 2 and "has no task embeddings" in capsys.readouterr().err


def test_method_label_names_the_method_overrides(store):
    from srtd_torchrl.train import method_label

    cfg = train_cfg(store.root, "method=srtd", "method.stages.embedding.n=8")
    assert method_label(cfg, ["method=srtd", "method.stages.embedding.n=8", "seed=1"]) == "srtd[embedding.n=8]"
    assert method_label(cfg, ["seed=1"]) == "srtd"


def test_a_parallel_multirun_sweep_writes_one_result_per_run_then_a_summary(store, tmp_path):
    import subprocess
    import sys

    from srtd_torchrl.evaluation.summarize import summarize
    from srtd_torchrl.threads import usable_cores

    command = [sys.executable, "-m", "srtd_torchrl.train", "-m", "method=td3bc,cql", "seed=0,1", "scale=smoke",
               f"data_root={store.root}", "logger=none", "method.agent.hidden=[32,32]", "scale.train.eval_episodes=1",
               "env.max_episode_steps=10", f"hydra.sweep.dir={tmp_path}", "hydra/launcher=local_parallel"]
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    results = [json.loads(path.read_text()) for path in tmp_path.rglob("results.json")]
    assert len(results) == 4
    assert {r["threads"] for r in results} == {max(usable_cores() // 2, 1)}  # two jobs at once share the cores
    text = summarize(tmp_path)
    assert "(n=2)" in text and (tmp_path / "summary.csv").exists()


def test_threads_are_set_recorded_and_checked(store, tmp_path):
    before = torch.get_num_threads()
    try:
        results = run_training(train_cfg(store.root, "threads=1"), tmp_path, progress=False)
        assert results["threads"] == 1 == torch.get_num_threads()
    finally:
        torch.set_num_threads(before)
    with pytest.raises(SrtdError, match=r"^conf/train.yaml: threads: got 'many', expected 'auto' or an integer >= 1$"):
        prepare(train_cfg(store.root, "threads=many"), tmp_path / "bad")


def test_cds_relabels_a_recorded_mix_and_trains(tmp_path):
    store = recorded_mt10_store(tmp_path / "data", episodes=2, steps=10)
    cfg = train_cfg(store.root, "method=cds", "dataset=mr10", "method.agent.loss.num_random=2", "scale.train.batch_size=64")
    results = run_training(cfg, tmp_path / "run", progress=False)
    assert results["method"] == "cds" and results["updates"] == 30
    assert 0.0 <= results["last_losses"]["shared_fraction"] <= 1.0
    assert len(list(store.root.rglob("task_rewards-*.pt"))) == 10


def test_cds_refuses_datasets_it_cannot_replay(store, tmp_path):
    with pytest.raises(DatasetError, match="config_index: missing"):
        prepare(train_cfg(store.root, "method=cds", "method.agent.loss.num_random=2"), tmp_path)


@pytest.mark.parametrize("override, problem", [("method.agent.loss.chunk_rows=0", "FusedCQLLoss: chunk_rows: got 0"),
                                               ("method.agent.precision=fp16", "FusedCQL: precision: got 'fp16'")])
def test_a_refused_method_setting_names_the_method_config(store, override, problem):
    cfg = train_cfg(store.root, "method=cql", override)
    with pytest.raises(SrtdError, match=f"conf/method/cql.yaml: agent: {problem}"):
        build_method(cfg, observation_dim=3, context_dim=2, action_dim=2, normalizer=None)


def test_a_device_this_machine_lacks_fails_before_training(store, tmp_path, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(SrtdError, match="conf/train.yaml: device: got 'cuda', but this machine has no CUDA device"):
        prepare(train_cfg(store.root, "device=cuda"), tmp_path)
    with pytest.raises(SrtdError, match="device: got 'gpu', expected 'cpu', 'cuda', 'cuda:<index>' or 'auto'"):
        prepare(train_cfg(store.root, "device=gpu"), tmp_path)
    assert not list(tmp_path.rglob("checkpoint.pt"))


def test_auto_without_a_gpu_trains_on_the_cpu_as_the_default_does(store, tmp_path, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    default = run_training(train_cfg(store.root, "scale.train.updates.default=5"), tmp_path / "cpu", progress=False)
    auto = run_training(train_cfg(store.root, "scale.train.updates.default=5", "device=auto"), tmp_path / "auto",
                        progress=False)
    assert auto["last_losses"] == default["last_losses"] and auto["config"]["device"] == "auto"


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
@pytest.mark.parametrize("method", ["td3bc", "cql", "pcgrad", "srtd_id"])
def test_training_on_a_gpu_evaluates_and_resumes(store, tmp_path, method):
    overrides = ["device=cuda", f"method={method}", "scale.train.updates.default=20", "scale.train.checkpoint_every=10",
                 "scale.train.eval_every=10", "scale.embedding.epochs=1", *SMALL.get(method, [])]
    first = run_training(train_cfg(store.root, *overrides), tmp_path, progress=False)
    assert first["updates"] == 20 and all(v == v for v in first["last_losses"].values())
    again = run_training(train_cfg(store.root, *overrides[:2], "scale.train.updates.default=30",
                                   *overrides[3:]), tmp_path, progress=False)
    assert again["resumed_from"] == 20 and again["updates"] == 30


def test_an_agent_setting_beside_the_agent_is_refused_not_ignored(store, tmp_path):
    # the layout before method.agent: +method.loss.alpha would otherwise reach nothing
    with pytest.raises(SrtdError, match=r"^conf/method/td3bc.yaml: loss: not a key of a method .*method.agent.loss"):
        prepare(train_cfg(store.root, "+method.loss.alpha=0.3"), tmp_path)
    assert not (tmp_path / "run.json").exists()
