"""A run folder holds one run: a rerun with other settings is refused and leaves it as it was; one writer at a time."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module

from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.data.named_mixes import named_mix
from srtd_torchrl.envs import get_suite
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.folder_lock import FolderBusyError, FolderLock
from srtd_torchrl.train import run_training
from srtd_torchrl.trainers.run_identity import RUN_FILE, differences, in_todays_terms, method_in_stages, run_identity
from tests.conftest import write_synthetic
from tests.train_fixtures import SMALL_NETS, synthetic_mt10_store, train_cfg


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


def contents(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_rerun_with_other_settings_is_refused_and_changes_nothing(store, tmp_path):
    run = tmp_path / "run"
    run_training(train_cfg(store.root), run, progress=False)
    before = contents(run)
    with pytest.raises(SrtdError) as refused:
        run_training(train_cfg(store.root, "scale.train.batch_size=64", "seed=1"), run, progress=False)
    assert str(refused.value) == (
        f"{run / RUN_FILE}: this folder holds a run of other settings (scale.train.batch_size: was 32, now 64; "
        "seed: was 0, now 1); resume it with its own settings, or train into a new folder (hydra.run.dir=...)")
    assert contents(run) == before


def test_a_larger_budget_trains_a_finished_run_further_and_is_recorded(store, tmp_path):
    run = tmp_path / "run"
    first = run_training(train_cfg(store.root, "logger=none"), run, progress=False)
    # the budget, logging, threads and the store's place are not the run's identity
    further = run_training(train_cfg(store.root, "scale.train.updates.default=40", "threads=1",
                                     "scale.train.log_every=10", f"data_root={store.root}/."), run, progress=False)
    assert (first["updates"], further["updates"], further["resumed_from"]) == (30, 40, 30)
    record = json.loads((run / RUN_FILE).read_text())
    assert [s["updates"] for s in record["sessions"]] == [30, 40]
    assert record["identity"] == run_identity(train_cfg(store.root))
    assert "scale.train.updates.default" not in record["identity"] and record["identity"]["seed"] == 0


def test_a_rerun_on_other_data_under_the_same_mix_is_refused_and_changes_nothing(store, tmp_path):
    run, other = tmp_path / "run", synthetic_mt10_store(tmp_path / "other")
    task, quality = "push-v3", named_mix("mr5_rp3_me2").assign(get_suite("mt10").tasks)["push-v3"]
    write_synthetic(other, task, quality, episodes=4, lengths=(10,), seed=99, max_episode_steps=10, overwrite=True)
    first = run_training(train_cfg(store.root), run, progress=False)
    assert first["datasets"] == json.loads((run / RUN_FILE).read_text())["data"]
    assert [d["task"] for d in first["datasets"]] == list(get_suite("mt10").tasks)
    before = contents(run)
    with pytest.raises(SrtdError) as refused:  # the same settings, a store whose push-v3 data is not the run's
        run_training(train_cfg(other.root, "scale.train.updates.default=40"), run, progress=False)
    was = next(d["checksum"] for d in first["datasets"] if d["task"] == task)
    now = other.load(get_suite("mt10").name, task, quality).metadata.checksum
    assert str(refused.value) == (
        f"{run / RUN_FILE}: data: this folder's run trained on other datasets ({task} {quality}: was synthetic data "
        f"{was}, now synthetic data {now}); resume it on its own data (data_root=...), or train into a new folder "
        "(hydra.run.dir=...)")
    assert contents(run) == before


def test_a_record_from_before_it_named_its_data_resumes_and_names_it(store, tmp_path):
    run = tmp_path / "run"
    first = run_training(train_cfg(store.root), run, progress=False)
    record = json.loads((run / RUN_FILE).read_text())
    (run / RUN_FILE).write_text(json.dumps({k: v for k, v in record.items() if k != "data"}))  # an earlier version's
    further = run_training(train_cfg(store.root, "scale.train.updates.default=40"), run, progress=False)
    assert further["resumed_from"] == 30
    assert json.loads((run / RUN_FILE).read_text())["data"] == first["datasets"]


def test_a_started_folder_without_a_record_is_refused(store, tmp_path):
    run = tmp_path / "run"
    run_training(train_cfg(store.root), run, progress=False)
    (run / RUN_FILE).unlink()  # as an earlier version left it
    with pytest.raises(SrtdError, match=r"run.json: missing, but .* holds a started run \(checkpoint.pt\) whose "
                                         "settings are unknown"):
        run_training(train_cfg(store.root), run, progress=False)
    (run / RUN_FILE).write_text("[1, 2]")
    with pytest.raises(SrtdError, match=r"run.json: expected an object with identity, hydra, sessions"):
        run_training(train_cfg(store.root), run, progress=False)


def test_a_second_writer_is_refused_at_once(store, tmp_path):
    run = tmp_path / "run"
    with FolderLock(run, busy="held by this test"), pytest.raises(
            FolderBusyError, match="another srtd-train is writing this run folder; wait for it"):
        run_training(train_cfg(store.root), run, progress=False)
    assert not (run / RUN_FILE).exists()


def test_srtd_train_refuses_a_changed_rerun_and_puts_hydra_s_record_back(store, tmp_path):
    run = tmp_path / "run"
    command = [sys.executable, "-m", "srtd_torchrl.train", f"data_root={store.root}", "scale=smoke", "logger=none",
               *SMALL_NETS, f"hydra.run.dir={run}"]
    assert subprocess.run(command, capture_output=True, text=True, timeout=300).returncode == 0
    hydra_record = contents(run / ".hydra")
    done = subprocess.run([*command, "seed=1"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith(f"srtd-train: error: {run / RUN_FILE}: this folder holds "
                                                           "a run of other settings (seed: was 0, now 1)")
    assert contents(run / ".hydra") == hydra_record


@pytest.mark.parametrize(("recorded", "accepted"), [
    ({"scale.train.normalize_observations": False}, True),  # what 'none' was written as before it had a name
    ({"scale.train.normalize_observations": True}, False),  # not 'global': that divided by max(std, 1e-3)
    ({"env.configurations": None}, True),  # a run from before the setting existed ran on mt1
    ({"scale.scripted.noise_correlation": None}, True),  # its scale's scripted source had i.i.d. noise
])
def test_a_run_recorded_by_an_earlier_version_resumes_where_its_settings_mean_todays(store, tmp_path, recorded,
                                                                                      accepted):
    cfg = train_cfg(store.root, "scale.train.updates.default=4", "scale.train.eval_every=0",
                    "scale.train.normalize_observations=none")  # what an earlier version's run had
    run_training(cfg, tmp_path, progress=False)
    record = json.loads((tmp_path / RUN_FILE).read_text())
    for key, value in recorded.items():
        if value is None:
            del record["identity"][key]
        else:
            record["identity"][key] = value
    (tmp_path / RUN_FILE).write_text(json.dumps(record))
    if accepted:
        assert run_training(cfg, tmp_path, progress=False)["updates"] == 4
    else:
        with pytest.raises(SrtdError, match="normalize_observations: was True, now 'none'"):
            run_training(cfg, tmp_path, progress=False)


BEFORE_STAGES = json.loads((Path(__file__).parent / "identity_before_stages.json").read_text())


def shipped_identity(method):
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        return run_identity(compose("train", overrides=[f"method={method}", "scale=smoke"]))


@pytest.mark.parametrize("method", sorted(BEFORE_STAGES))
def test_a_method_recorded_before_agent_and_stages_existed_reads_as_todays(method):
    # identity_before_stages.json: each shipped method's keys as the last version without method.agent and
    # method.stages (d3ffb9f) recorded them, at scale=smoke
    today = {k: v for k, v in shipped_identity(method).items() if k.startswith("method.")}
    assert in_todays_terms(BEFORE_STAGES[method], today) == today
    assert method_in_stages(today) is today  # today's keys are left alone


def test_an_old_method_record_with_another_setting_still_differs_in_todays_key():
    today = shipped_identity("srtd")
    old = {**BEFORE_STAGES["srtd"], "method.n": 8, "method.loss.alpha": 1.0}
    recorded = {**{k: v for k, v in today.items() if not k.startswith("method.")}, **old}
    assert differences(in_todays_terms(recorded, today), today) == [
        "method.agent.loss.alpha: was 1.0, now 2.5", "method.stages.embedding.n: was 8, now 4"]


def test_row_blocks_and_hand_gradients_are_how_it_runs_not_which_run_it_is():
    # like `threads`, they change the rounding only; a run recorded before they existed resumes
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        on, off = (run_identity(compose("train", overrides=["method=srtd", "scale=smoke", *extra]))
                   for extra in ([], ["method.stages.embedding.row_blocks=false", "method.agent.row_blocks=false",
                                      "method.agent.hand_gradients=false"]))
    assert on == off and not any("row_blocks" in key or "hand_gradients" in key for key in on)


def test_a_cql_run_recorded_with_other_critic_calls_resumes_as_today_s():
    # chunk_rows sizes the critics' calls (1,024 until row blocks, 4,096 since): the rounding, not the run
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        today = run_identity(compose("train", overrides=["method=cql", "scale=smoke"]))
    recorded = {**today, "method.agent.loss.chunk_rows": 1024}
    assert "method.agent.loss.chunk_rows" not in today
    assert differences(in_todays_terms(recorded, today), today) == []


def test_an_embedding_recorded_before_its_precision_existed_ran_in_fp32():
    today = shipped_identity("srtd")
    recorded = {k: v for k, v in today.items() if k != "method.stages.embedding.precision"}
    assert in_todays_terms(recorded, today) == today
    bf16 = {**today, "method.stages.embedding.precision": "bf16"}
    assert differences(in_todays_terms(recorded, bf16), bf16) == [
        "method.stages.embedding.precision: was 'fp32', now 'bf16'"]
