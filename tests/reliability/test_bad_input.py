"""Bad input gives one clear error line (file, key, expected) and exit status 2, and loses nothing."""

import errno

import pytest

from srtd_torchrl.data import DatasetStore, load_dataset
from srtd_torchrl.data.cli import main as data_cli
from srtd_torchrl.errors import DatasetError, MixError, exit_on_bad_input
from srtd_torchrl.train import prepare
from tests.conftest import metadata_for, write_synthetic
from tests.reliability.conftest import command
from tests.train_fixtures import synthetic_mt10_store, train_cfg


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


def train(store, *overrides):
    return command("srtd_torchrl.train", f"data_root={store.root}", "scale=smoke", "env.max_episode_steps=10",
                   "logger=none", *overrides)


def test_mix_that_does_not_add_up(store, bad_input, tmp_path):
    bad_input(train(store, "dataset.counts.MR=6", f"hydra.run.dir={tmp_path}"), "counts: MR 6, RP 3, ME 2 adds up to 11")


# srtd-train reports every SrtdError as the test above checks; these are checked in this process, without the
# 8 s start of a command
@pytest.mark.parametrize("override, problem", [
    ("+dataset.counts.GOOD=1", "conf/dataset/mr5_rp3_me2.yaml: counts.GOOD: unknown quality, expected one of"),
    ("env=drone", "conf/dataset/mr5_rp3_me2.yaml: suite: the mix is for 'mt10', the run uses env 'drone'"),
], ids=["unknown-quality", "wrong-suite"])
def test_a_bad_mix_is_refused_before_training(store, tmp_path, override, problem):
    with pytest.raises(MixError) as refused:
        prepare(train_cfg(store.root, override), tmp_path)
    assert str(refused.value).startswith(problem)
    assert not list(tmp_path.rglob("checkpoint.pt"))


def test_observation_dimension_mismatch(tmp_path):
    store = synthetic_mt10_store(tmp_path / "store")
    write_synthetic(DatasetStore(store.root), "push-v3", "MR", overwrite=True, obs_dim=12, max_episode_steps=10)
    with pytest.raises(MixError) as refused:
        prepare(train_cfg(store.root), tmp_path / "run")
    assert str(refused.value) == (f"{store.path('mt10', 'push-v3', 'MR') / 'dataset.json'}: observation_dim: "
                                  "got 12, expected 39 like the rest of the mix")


def test_nan_in_the_data(tmp_path, bad_input):
    from tensordict import TensorDict

    store = synthetic_mt10_store(tmp_path / "store")
    data = TensorDict.load_memmap(store.path("mt10", "door-open-v3", "MR") / "data")
    data["next", "reward"][3] = float("nan")
    bad_input(train(store, f"hydra.run.dir={tmp_path / 'run'}"), "next.reward: non-finite value")


def test_an_empty_dataset_cannot_be_written(tmp_path):
    with pytest.raises(DatasetError, match="no episodes to write"):
        DatasetStore(tmp_path).write([], metadata_for("reach-v3", "MR"))
    assert not any(tmp_path.iterdir())


def test_a_data_root_that_is_a_file(tmp_path, bad_input, capsys):
    (tmp_path / "file").write_text("")
    bad_input(command("data_collection.collect", f"data_root={tmp_path / 'file'}", "behavior=scripted",
                      "tasks=[reach-v3]", f"hydra.run.dir={tmp_path / 'run'}"), "data_root: is a file")
    with pytest.raises(SystemExit) as exited:
        data_cli(["list", str(tmp_path / "file")])
    assert exited.value.code == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("srtd-data: error: ") and "data_root: is a file" in err[0]


def test_a_full_disk_during_a_dataset_write_loses_nothing(tmp_path, monkeypatch, capsys):
    import srtd_torchrl.data.dataset as module

    store = DatasetStore(tmp_path)
    old = write_synthetic(store, "reach-v3", "MR")

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(store.path("mt10", "reach-v3", "MR")))

    monkeypatch.setattr(module, "_swap_into_place", full)

    @exit_on_bad_input("srtd-collect")
    def rewrite():
        write_synthetic(store, "reach-v3", "MR", seed=9, overwrite=True)

    with pytest.raises(SystemExit) as exit_:
        rewrite()
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and "No space left on device" in err[0] and "reach-v3/MR" in err[0]
    assert load_dataset(old.path).metadata.checksum == old.metadata.checksum
    assert not [p for p in old.path.parent.iterdir() if p.name != "MR"]


def test_a_second_collector_on_the_same_task_is_refused(tmp_path, bad_input):
    from data_collection.lock import TaskLock

    work = tmp_path / "data/.collect/mt10/reach-v3/scripted-seed0"
    with TaskLock(work):
        bad_input(command("data_collection.collect", f"data_root={tmp_path / 'data'}", "behavior=scripted",
                          "tasks=[reach-v3]", f"hydra.run.dir={tmp_path / 'run'}"), "another collector is working")
