"""Round trip of the dataset format, and one test per refused bad input."""

import json
import os
import shutil

import pytest
import torch

from data_collection.episodes import record_episode
from srtd_torchrl.data import BehaviorPolicy, load_dataset, remove_stale_temporaries, write_dataset
from srtd_torchrl.data.checksum import tensor_checksum
from srtd_torchrl.envs import get_suite
from srtd_torchrl.errors import DatasetError
from tests.conftest import metadata_for, synthetic_episode, write_synthetic


def test_round_trip_keeps_every_tensor_and_fills_metadata(written):
    meta = written.metadata
    assert (meta.num_episodes, meta.num_transitions) == (3, 21)
    assert meta.checksum == tensor_checksum(written.data)
    assert {"torch", "torchrl", "tensordict"} <= set(meta.package_versions)
    again = load_dataset(written.path)
    assert again.metadata == meta
    assert again.data["episode"].tolist() == [0] * 7 + [1] * 5 + [2] * 9
    assert again.data["step_count"][:8].tolist() == [0, 1, 2, 3, 4, 5, 6, 0]
    assert again.data["next", "done"].squeeze(-1).nonzero().squeeze(-1).tolist() == [6, 11, 20]
    assert (again.data["task_id"] == 0).all()


def test_the_data_folder_is_a_tensordict_memmap(written):
    from tensordict import TensorDict

    data = TensorDict.load_memmap(written.path / "data")
    assert data["observation"].dtype == torch.float32 and data.batch_size == (21,)
    assert json.loads((written.path / "dataset.json").read_text())["quality"] == "MR"


def test_real_env_episodes_round_trip(tmp_path):
    env = get_suite("mt10").make_env("drawer-close-v3", max_episode_steps=8)
    episodes = [record_episode(env, lambda o: env.action_space.sample(), behavior_id=0, seed=s) for s in (0, 1)]
    meta = metadata_for("drawer-close-v3", "ME", max_episode_steps=8)
    dataset = write_dataset(tmp_path / "ds", episodes, meta)
    assert dataset.metadata.num_transitions == 16
    torch.testing.assert_close(dataset.data["action"][:8], episodes[0]["action"])
    torch.testing.assert_close(dataset.data["next", "env_reward"][8:], episodes[1]["next", "env_reward"])
    # the optional config_index: each episode's Meta-World configuration, kept through the round trip
    assert dataset.data["config_index"].tolist() == [int(e["config_index"][0]) for e in episodes for _ in range(8)]
    assert load_dataset(dataset.path).data["config_index"].dtype == torch.int64


def test_config_index_is_optional_but_checked_when_present(tmp_path, written):
    assert "config_index" not in written.data.keys()
    episode = synthetic_episode(4, seed=0)
    episode["config_index"] = torch.full((4,), 3, dtype=torch.int32)
    with pytest.raises(DatasetError, match="config_index.*int64"):
        write_dataset(tmp_path / "bad", [episode], metadata_for("reach-v3", "MR"))
    assert not (tmp_path / "bad").exists()


def test_existing_dataset_is_kept_unless_overwrite(store, written):
    with pytest.raises(DatasetError, match="already exists"):
        write_synthetic(store, "reach-v3", "MR", seed=1)
    assert load_dataset(written.path).metadata.checksum == written.metadata.checksum
    replaced = write_synthetic(store, "reach-v3", "MR", seed=1, overwrite=True)
    assert replaced.metadata.checksum != written.metadata.checksum
    assert [p.name for p in written.path.parent.iterdir()] == ["MR"]


def test_bad_episodes_are_refused_before_anything_is_written(tmp_path):
    bad = synthetic_episode(5, seed=0)
    bad["next", "reward"][2] = float("nan")
    with pytest.raises(DatasetError, match="next.reward: non-finite"):
        write_dataset(tmp_path / "ds", [bad], metadata_for("reach-v3", "MR"))
    assert not (tmp_path / "ds").exists() and list(tmp_path.iterdir()) == []


def _rewrite_meta(path, **changes):
    raw = json.loads((path / "dataset.json").read_text())
    raw.update(changes)
    (path / "dataset.json").write_text(json.dumps(raw))


def _corrupt_tensor(path, name, fn):
    from tensordict import TensorDict

    data = TensorDict.load_memmap(path / "data")
    parts = name.split(".")
    key = tuple(parts) if len(parts) > 1 else parts[0]
    value = data.get(key).clone()
    fn(value)
    data.get(key).copy_(value)


@pytest.mark.parametrize(
    "damage, match",
    [
        (lambda p: shutil.rmtree(p / "data" / "next"), "next.observation: missing"),
        (lambda p: (p / "data" / "meta.json").write_text("{"), "meta.json: observation: not valid JSON"),
        (lambda p: os.remove(p / "data" / "action.memmap"), "action: missing tensor file"),
        (lambda p: os.truncate(p / "data" / "observation.memmap", 100), "observation: file holds 100 bytes"),
        (lambda p: os.remove(p / "dataset.json"), "missing .an interrupted write"),
        (lambda p: (p / "dataset.json").write_text("{not json"), "not valid JSON"),
        (lambda p: _rewrite_meta(p, quality="GOOD"), "quality: got 'GOOD'"),
        (lambda p: _rewrite_meta(p, format_version=99), "format_version: got 99, expected 1"),
        (lambda p: _rewrite_meta(p, num_transitions="21"), "num_transitions: expected a non-negative integer"),
        (lambda p: _rewrite_meta(p, num_transitions=20), r"observation: shape \[21, 39\], expected \[20, 39\]"),
        (lambda p: _rewrite_meta(p, observation_dim=40), r"observation: shape \[21, 39\], expected \[21, 40\]"),
        (lambda p: _rewrite_meta(p, behavior_policies=[]), "behavior_policies: expected a non-empty list"),
        (lambda p: _rewrite_meta(p, num_episodes=4), "num_episodes: dataset.json says 4, tensors hold 3"),
        (lambda p: _rewrite_meta(p, max_episode_steps=8), "step_count: an episode has 9 steps"),
        (lambda p: _rewrite_meta(p, checksum="sha256:0"), "checksum: tensors hash to"),
    ],
)
def test_damaged_dataset_is_refused_naming_file_and_key(written, damage, match):
    damage(written.path)
    with pytest.raises(DatasetError, match=match) as err:
        load_dataset(written.path)
    assert str(written.path) in str(err.value)


def _flip_dtype(path):
    meta = json.loads((path / "data" / "meta.json").read_text())
    meta["task_id"]["dtype"] = "torch.int32"
    (path / "data" / "meta.json").write_text(json.dumps(meta))


@pytest.mark.parametrize(
    "name, corrupt, match",
    [
        ("next.reward", lambda v: v.__setitem__(3, float("nan")), "next.reward: non-finite value .NaN or inf. at transition 3"),
        ("observation", lambda v: v.__setitem__((0, 0), float("inf")), "observation: non-finite"),
        ("action", lambda v: v.__setitem__((1, 1), 1.5), r"action: values outside \[-1, 1\]"),
        ("task_id", lambda v: v.__setitem__(0, 4), "task_id: expected every value to be 0"),
        ("episode", lambda v: v.__setitem__(8, 2), "episode: expected ids 0..E-1"),
        ("step_count", lambda v: v.__setitem__(3, 9), "step_count: expected 0, 1, 2"),
        ("next.done", lambda v: v.__setitem__(2, True), "next.done: expected done == terminated"),
        ("next.truncated", lambda v: v.__setitem__(6, False), "next.done: expected done =="),
        ("next.observation", lambda v: v.__setitem__((2, 0), 99.0), r"next.observation: expected next.observation\[t\]"),
        ("behavior_id", lambda v: v.__setitem__(0, 7), "behavior_id: value 7 is not in behavior_policies"),
        ("next.env_reward", lambda v: v.__setitem__((5, 0), v[5, 0] + 1e-3), "checksum: tensors hash"),
    ],
)
def test_corrupted_tensors_are_refused(written, name, corrupt, match):
    _corrupt_tensor(written.path, name, corrupt)
    with pytest.raises(DatasetError, match=match):
        load_dataset(written.path)


def test_wrong_dtype_in_stored_metadata_is_refused(written):
    _flip_dtype(written.path)
    with pytest.raises(DatasetError, match="task_id: dtype torch.int32, expected torch.int64"):
        load_dataset(written.path)


def test_flipped_bytes_are_caught_by_the_checksum(written):
    target = written.path / "data" / "next" / "env_reward.memmap"
    raw = bytearray(target.read_bytes())
    raw[10] ^= 0xFF
    target.write_bytes(bytes(raw))
    with pytest.raises(DatasetError, match="checksum"):
        load_dataset(written.path)


def test_half_written_folder_is_never_loaded_and_is_cleaned(tmp_path, written, monkeypatch):
    import srtd_torchrl.data.dataset as module

    temporaries = []

    def killed(tmp, path):
        temporaries.append(tmp.name)
        raise KeyboardInterrupt("killed between writing and renaming")

    monkeypatch.setattr(module, "_swap_into_place", killed)
    target = written.path.parent / "RP"
    with pytest.raises(KeyboardInterrupt):
        write_dataset(target, [synthetic_episode(4, seed=1)], metadata_for("reach-v3", "RP"))
    assert not target.exists()
    assert temporaries[0].startswith(f".RP.tmp-{os.getpid()}-")  # whose write it was, for `srtd-data clean`
    # a SIGKILL would leave the temporary folder; recreate that state and check both paths
    leftover = written.path.parent / ".RP.tmp-deadbeef"
    shutil.copytree(written.path, leftover)
    with pytest.raises(DatasetError, match="unfinished write"):
        load_dataset(leftover)
    assert remove_stale_temporaries(written.path.parent) == [leftover]
    assert load_dataset(written.path).metadata.num_transitions == 21


def test_an_overwrite_killed_between_renames_restores_the_old_dataset(written):
    aside = written.path.with_name(".MR.replaced-12345678")
    os.rename(written.path, aside)  # the state after the first of the two renames
    assert load_dataset(written.path).metadata.checksum == written.metadata.checksum
    assert not aside.exists()


def test_behavior_policies_must_have_unique_ids(tmp_path):
    meta = metadata_for("reach-v3", "MR")
    raw = meta.to_dict()
    raw["behavior_policies"] = [{"id": 0, "name": "a"}, {"id": 0, "name": "b"}]
    from srtd_torchrl.data import DatasetMetadata

    with pytest.raises(DatasetError, match="duplicate ids"):
        DatasetMetadata.from_dict(raw, source="x.json")
    assert BehaviorPolicy(id=0, name="a").success_rate is None
