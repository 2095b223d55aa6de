"""Smoke collection end to end, with both behaviour sources."""

import json
import tempfile

import numpy as np
import pytest
import torch

from data_collection.collect import run_collection
from data_collection.state import CollectionState
from srtd_torchrl.data import QUALITIES
from srtd_torchrl.envs import get_suite
from srtd_torchrl.envs.relabel import MetaWorldRelabeller
from srtd_torchrl.errors import SrtdError
from tests.conftest import open_bars

TASKS = "tasks=[reach-v3,drawer-close-v3]"


def _check_store(store, source):
    for task in ("reach-v3", "drawer-close-v3"):
        state = CollectionState.load(store.root / ".collect" / "mt10" / task / f"{source}-seed0" / "state.json")
        medium = state.entry(state.medium_id)
        for quality in QUALITIES:
            dataset = store.load("mt10", task, quality)  # validates everything, checksum included
            meta = dataset.metadata
            assert meta.behavior_source == source and meta.max_episode_steps == 50
            assert {"medium", "expert", "best_online_return"} <= set(meta.extra)
            assert meta.extra["medium"]["met"] == state.medium_met
            config = dataset.data["config_index"]
            assert ((config >= 0) & (config < 50)).all()
            if quality == "MR":  # the episodes replay exactly from (config_index, actions): CDS can relabel them
                first = dataset.data[dataset.data["episode"] == 0]
                raw = MetaWorldRelabeller(get_suite("mt10"), max_episode_steps=50).episode_raw_rewards(
                    task, config_index=int(first["config_index"][0]), actions=first["action"].numpy(),
                    next_observations=first["next", "observation"].numpy(), targets=[task])
                np.testing.assert_allclose(raw[:, 0], first["next", "env_reward"].squeeze(-1).numpy(), rtol=1e-6)
            ids = set(dataset.data["behavior_id"].tolist())
            assert ids == {p.id for p in meta.behavior_policies}
            if quality == "MR":  # only what acted before the medium policy was obtained
                assert all(state.entry(i).id <= medium.id for i in ids)
                assert all((state.entry(i).training_step or 0) <= medium.training_step for i in ids)
            if quality == "MIX-EPI":
                per_episode = [len(set(dataset.data["behavior_id"][dataset.data["episode"] == e].tolist()))
                               for e in range(meta.num_episodes)]
                assert min(per_episode) >= 2
            if quality == "ME":
                assert state.expert_id in ids


def test_scripted_collection_writes_every_quality(collect_cfg):
    store = run_collection(collect_cfg("behavior=scripted", TASKS))
    _check_store(store, "scripted")
    reach_me = store.load("mt10", "reach-v3", "ME").metadata
    assert reach_me.extra["expert"]["policy"].startswith("scripted-noise")


def test_sac_collection_writes_every_quality_with_stand_ins_said(collect_cfg, tmp_path, monkeypatch):
    scratch = tmp_path / "tmpdir"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    store = run_collection(collect_cfg("behavior=sac", TASKS))
    assert not list(scratch.iterdir()), "SAC training left files in the system's temporary folder"
    _check_store(store, "sac")
    meta = store.load("mt10", "reach-v3", "MR").metadata
    assert meta.extra["expert"]["met"] is False and meta.extra["expert"]["stand_in_rule"]
    assert all(p.name.startswith("sac-") for p in meta.behavior_policies)
    assert not list(store.root.glob("**/*.monitor.csv")) and not list(store.root.parent.glob("**/events.out.*"))


# SAC's same-seed check is slow; the default suite covers it through the kill test, which
# compares a killed and resumed SAC collection with an uninterrupted one of the same seed.
@pytest.mark.parametrize("behavior", ["scripted", pytest.param("sac", marks=pytest.mark.slow)])
def test_same_seed_gives_the_same_datasets(collect_cfg, tmp_path, behavior):
    first = run_collection(collect_cfg(f"behavior={behavior}", "tasks=[reach-v3]"))
    second = run_collection(collect_cfg(f"behavior={behavior}", "tasks=[reach-v3]", f"data_root={tmp_path / 'again'}"))
    other = run_collection(collect_cfg(f"behavior={behavior}", "tasks=[reach-v3]", f"data_root={tmp_path / 'other'}", "seed=1"))
    for quality in QUALITIES:
        a, b, c = (s.load("mt10", "reach-v3", quality).metadata.checksum for s in (first, second, other))
        assert a == b and a != c


def test_finished_tasks_are_skipped(collect_cfg):
    cfg = collect_cfg("behavior=scripted", "tasks=[reach-v3]")
    store = run_collection(cfg)
    stamp = (store.path("mt10", "reach-v3", "MR") / "dataset.json").stat().st_mtime_ns
    run_collection(cfg)
    assert (store.path("mt10", "reach-v3", "MR") / "dataset.json").stat().st_mtime_ns == stamp


def test_a_killed_collectors_unfinished_write_is_removed_when_the_dataset_is_written(collect_cfg, tmp_path):
    killed_write = tmp_path / "data" / "mt10" / "reach-v3" / ".MR.tmp-deadbeef"  # what a SIGKILL mid-write leaves
    (killed_write / "data").mkdir(parents=True)
    other = tmp_path / "data" / "mt10" / "reach-v3" / ".ME.tmp-deadbeef"  # a quality this run does not write
    other.mkdir()
    store = run_collection(collect_cfg("behavior=scripted", "tasks=reach-v3", "qualities=MR"))
    assert store.exists("mt10", "reach-v3", "MR") and not killed_write.exists()
    assert store.unfinished() == [other]


def test_one_task_and_one_quality_may_be_named_without_brackets(collect_cfg):
    store = run_collection(collect_cfg("behavior=scripted", "tasks=reach-v3", "qualities=MR"))
    assert [(e.task, e.quality) for e in store.entries()] == [("reach-v3", "MR")]


def interrupt_after_the_first_level(monkeypatch):
    """Make a scripted collection stop (KeyboardInterrupt) as it appends its second noise level; returns the undo."""
    import data_collection.scripted as scripted

    calls = {"n": 0}
    original = scripted.EpisodeStream.append

    def killed_after_first_level(self, episodes):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt("killed")
        return original(self, episodes)

    monkeypatch.setattr(scripted.EpisodeStream, "append", killed_after_first_level)
    return lambda: monkeypatch.setattr(scripted.EpisodeStream, "append", original)


def test_an_interrupted_scripted_run_resumes_to_the_same_datasets(collect_cfg, tmp_path, monkeypatch):
    reference = run_collection(collect_cfg("behavior=scripted", "tasks=[reach-v3]", f"data_root={tmp_path / 'ref'}"))
    undo = interrupt_after_the_first_level(monkeypatch)
    cfg = collect_cfg("behavior=scripted", "tasks=[reach-v3]")
    with pytest.raises(KeyboardInterrupt) as killed:  # its traceback keeps an unclosed bar alive
        run_collection(cfg)
    assert killed.traceback and not [bar for bar in open_bars() if bar.desc == "reach-v3 scripted"]
    undo()
    state = json.loads((tmp_path / "data/.collect/mt10/reach-v3/scripted-seed0/state.json").read_text())
    assert state["chunks"] == 1 and not state["finished"]
    store = run_collection(cfg)
    for quality in QUALITIES:
        assert store.load("mt10", "reach-v3", quality).metadata.checksum == \
            reference.load("mt10", "reach-v3", quality).metadata.checksum


def test_a_resume_under_other_settings_is_refused_and_changes_nothing(collect_cfg, tmp_path, monkeypatch):
    undo = interrupt_after_the_first_level(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        run_collection(collect_cfg("behavior=scripted", "tasks=[reach-v3]"))
    undo()
    work = tmp_path / "data/.collect/mt10/reach-v3/scripted-seed0"
    before = {p: p.read_bytes() for p in work.rglob("*") if p.is_file()}
    with pytest.raises(SrtdError) as refused:
        run_collection(collect_cfg("behavior=scripted", "tasks=[reach-v3]", "env.reward_transform=scaled"))
    assert str(refused.value) == (
        f"{work / 'state.json'}: settings: this task's collection was recorded under other settings "
        "(env.reward_transform: was 'relative', now 'scaled'); rerun with them, or use another data_root")
    assert {p: p.read_bytes() for p in work.rglob("*") if p.is_file()} == before
    assert not list((tmp_path / "data").glob("mt10/reach-v3/*/dataset.json"))
    state = json.loads((work / "state.json").read_text())
    assert state["settings"]["env.configurations"] == "mt1"
    state["settings"].pop("env.configurations")  # a state written before the setting existed collected on mt1
    state["settings"].pop("scale.scripted.noise_correlation")  # and with i.i.d. noise
    (work / "state.json").write_text(json.dumps(state))
    with pytest.raises(SrtdError, match=r"env.configurations: was 'mt1', now 'benchmark'"):
        run_collection(collect_cfg("behavior=scripted", "tasks=[reach-v3]", "env.configurations=benchmark"))
    without_configurations = work.joinpath("state.json").read_text()
    state = json.loads(without_configurations)
    state.pop("settings")  # a state an earlier version wrote
    (work / "state.json").write_text(json.dumps(state))
    with pytest.raises(SrtdError, match=r"state.json: settings: none recorded \(an earlier version's collection\)"):
        run_collection(collect_cfg("behavior=scripted", "tasks=[reach-v3]"))
    (work / "state.json").write_text(without_configurations)
    store = run_collection(collect_cfg("behavior=scripted", "tasks=[reach-v3]"))  # resumes: it collected on mt1
    assert store.load("mt10", "reach-v3", "MR").metadata.extra["configurations"] == "mt1"


@pytest.mark.parametrize(
    "override, match",
    [("behavior=ppo", "behavior: got 'ppo'"), ("qualities=[MR,XX]", "qualities: unknown"),
     ("tasks=[reach-v2]", "unknown task 'reach-v2'"),
     ("tasks=[]", r"^conf/collect.yaml: tasks: got \[\], expected task names, or null for every task$"),
     ("qualities=[]", r"qualities: got \[\], expected a subset of"), ("tasks=5", "tasks: got 5, expected"),
     ("threads=0", r"^conf/collect.yaml: threads: got 0, expected 'auto' or an integer >= 1$")],
)
def test_bad_config_fails_before_any_work(collect_cfg, tmp_path, override, match):
    with pytest.raises(SrtdError, match=match):
        run_collection(collect_cfg(override))
    assert not (tmp_path / "data").exists()


def test_stream_has_every_step_once(collect_cfg):
    store = run_collection(collect_cfg("behavior=sac", "tasks=[reach-v3]"))
    from data_collection.stream import EpisodeStream

    stream = EpisodeStream(store.root / ".collect/mt10/reach-v3/sac-seed0/stream").episodes()
    assert len(stream) == 400 // 50 and sum(e.batch_size[0] for e in stream) == 400
    starts = torch.stack([e["observation"][0] for e in stream])
    assert len({tuple(s.tolist()) for s in starts}) == len(stream)  # no episode recorded twice


def test_correlated_scripted_noise_is_collected_under_its_own_names(collect_cfg, tmp_path):
    cfg = collect_cfg("behavior=scripted", "tasks=[reach-v3]", "qualities=[MR]", "scale.scripted.noise_correlation=0.8",
                      f"data_root={tmp_path / 'correlated'}")
    correlated = run_collection(cfg).load("mt10", "reach-v3", "MR")
    iid = run_collection(collect_cfg("behavior=scripted", "tasks=[reach-v3]", "qualities=[MR]")).load(
        "mt10", "reach-v3", "MR")
    names = {p.name for p in correlated.metadata.behavior_policies}
    assert any(name.endswith("-rho0.8") for name in names) and "random" in names
    assert not any("rho" in p.name for p in iid.metadata.behavior_policies)
    rows = min(len(correlated.data), len(iid.data))
    assert not torch.equal(correlated.data["action"][:rows], iid.data["action"][:rows])
