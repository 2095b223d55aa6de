"""Export, load with the target library, compare every transition; import back."""

import json

import pytest
import torch

from srtd_torchrl.data import DatasetStore, load_dataset
from srtd_torchrl.data.exchange import export_hdf5, export_minari, export_replay_buffer, import_hdf5, import_minari
from tests.conftest import write_synthetic

h5py = pytest.importorskip("h5py")
KEYS = ["observation", "action", ("next", "observation"), ("next", "reward"), ("next", "env_reward"),
        ("next", "terminated"), ("next", "truncated"), ("next", "success"), "behavior_id"]


@pytest.fixture
def two(store):
    a = write_synthetic(store, "reach-v3", "MR", episodes=3)
    b = write_synthetic(store, "push-v3", "ME", episodes=2, seed=5)
    # the first push episode ends in a terminal state, not a time limit: the distinction must survive
    data = b.data
    data["next", "terminated"][6] = True
    data["next", "truncated"][6] = False
    return [a, load_dataset(b.path, verify_checksum=False)]


def same(a, b):
    for key in KEYS:
        assert torch.equal(a.get(key), b.get(key)), key


def test_hdf5_round_trip_keeps_every_transition_and_the_mix_task_ids(two, tmp_path):
    path = export_hdf5(two, tmp_path / "mix.hdf5")
    with h5py.File(path, "r") as f:
        assert f["observations"].shape == (21 + 12, 39) and set(f["infos/task_id"][:]) == {0, 1}
        assert f["terminals"][21 + 6] and not f["timeouts"][21 + 6] and f["timeouts"][20]
        meta = json.loads(f["metadata/datasets"][()])
        assert [m["task"] for m in meta] == ["reach-v3", "push-v3"]
    single = export_hdf5(two[:1], tmp_path / "reach.hdf5")
    back = import_hdf5(single, store=DatasetStore(tmp_path / "imported"), suite="mt10", task="reach-v3", quality="MR")
    assert back.metadata.num_episodes == 3 and back.metadata.behavior_source == "imported-hdf5"
    same(back.data, two[0].data)
    # what the file records is kept: the step limit (20; its longest episode has 9 steps) and the behaviour policies
    assert back.metadata.max_episode_steps == two[0].metadata.max_episode_steps == 20
    assert back.metadata.behavior_policies == two[0].metadata.behavior_policies


def test_hdf5_import_refuses_a_file_without_required_keys(tmp_path):
    from srtd_torchrl.errors import DatasetError

    with h5py.File(tmp_path / "bad.hdf5", "w") as f:
        f["observations"] = torch.zeros(3, 2).numpy()
    with pytest.raises(DatasetError, match="bad.hdf5: actions: missing"):
        import_hdf5(tmp_path / "bad.hdf5", store=DatasetStore(tmp_path / "s"), suite="mt10", task="reach-v3", quality="MR")


def test_minari_round_trip_with_minari_and_torchrl(two, tmp_path):
    minari = pytest.importorskip("minari")
    root = tmp_path / "minari"
    export_minari(two, "srtd/mt10-test-v0", root=root)
    loaded = minari.load_dataset("srtd/mt10-test-v0")
    assert loaded.total_episodes == 5 and loaded.total_steps == 33
    episodes = list(loaded.iterate_episodes())
    assert episodes[3].terminations[-1] and not episodes[3].truncations[-1] and episodes[2].truncations[-1]
    assert json.loads(loaded.storage.metadata["description"])["srtd_torchrl"][1]["task"] == "push-v3"
    from srtd_torchrl.errors import DatasetError

    into = dict(store=DatasetStore(tmp_path / "imported"), suite="mt10", task="reach-v3", quality="MR", root=root)
    with pytest.raises(DatasetError, match="srtd/mt10-test-v0: infos/task_id: holds transitions of 2 tasks"):
        import_minari("srtd/mt10-test-v0", **into)  # a mix is imported dataset by dataset
    export_minari(two[:1], "srtd/mt10-reach-v0", root=root)
    with pytest.raises(DatasetError, match=r"srtd/mt10-reach-v0: description: records reward_transform \['relative'\], "
                                           "expected 'scaled'"):
        import_minari("srtd/mt10-reach-v0", reward_transform="scaled", **into)
    one_task = minari.load_dataset("srtd/mt10-reach-v0")  # a one-task export rebuilds its env from the dataset alone
    env = one_task.recover_environment()
    assert env.unwrapped.task == "reach-v3" and env.unwrapped.max_episode_steps == 20
    assert env.observation_space.shape == (39,) and env.spec.id == "srtd/mt10-reach-v3"
    env.close()
    assert loaded.spec.env_spec is None  # two tasks: no one env; the description names each task's id
    assert json.loads(loaded.storage.metadata["description"])["env_ids"] == ["srtd/mt10-reach-v3", "srtd/mt10-push-v3"]
    back = import_minari("srtd/mt10-reach-v0", **into)
    assert back.metadata.reward_transform == "relative" and back.metadata.max_episode_steps == 20
    assert back.metadata.behavior_policies == two[0].metadata.behavior_policies
    same(back.data, two[0].data)
    from torchrl.data.datasets import MinariExperienceReplay

    from srtd_torchrl.data.exchange import minari_replay_buffer

    rb = minari_replay_buffer("srtd/mt10-test-v0", root=root, batch_size=8)  # value by value, every transition
    assert len(rb) == 33 and rb.sample().batch_size == torch.Size([8])
    everything = rb[:]
    for got, source in ((everything[:21], two[0].data), (everything[21:], two[1].data)):
        same(got, source)
        assert torch.equal(got["next", "done"], source["next", "terminated"] | source["next", "truncated"])
    assert everything["episode"].unique().tolist() == [0, 1, 2, 3, 4]
    upstream = MinariExperienceReplay("srtd/mt10-test-v0", batch_size=8, root=tmp_path / "torchrl",
                                      load_from_local_minari=True, download=False)
    # TorchRL 0.14.1's loader reads the right length and shapes but zeros (README, Export and import); this
    # fails once it is fixed upstream, to say the README's workaround can go
    assert len(upstream) == 33 and float(upstream[:]["observation"].abs().sum()) == 0.0


def test_replay_buffer_dump_opens_with_loads(two, tmp_path):
    from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer

    path = export_replay_buffer(two[0].data, tmp_path / "dump", batch_size=5)
    dump = json.loads((tmp_path / "dump" / "dump.json").read_text())
    assert dump == {"capacity": 21, "batch_size": 5, "buffer": "buffer"}
    rb = TensorDictReplayBuffer(storage=LazyMemmapStorage(dump["capacity"]))  # the README's lines
    rb.loads(path)
    assert len(rb) == 21 and rb.sample().batch_size == torch.Size([5])
    same(rb[:], two[0].data)
    with pytest.raises(FileExistsError):
        export_replay_buffer(two[0].data, tmp_path / "dump")


def test_command_line_export_and_import(two, tmp_path, capsys):
    from srtd_torchrl.data.exchange.cli import export_main, import_main

    root = str(two[0].path.parents[2])
    export_main(["hdf5", root, str(tmp_path / "r.hdf5"), "--task", "reach-v3", "--quality", "MR"])
    import_main(["hdf5", str(tmp_path / "r.hdf5"), str(tmp_path / "new"), "--task", "reach-v3", "--quality", "RP"])
    assert DatasetStore(tmp_path / "new").load("mt10", "reach-v3", "RP").metadata.num_transitions == 21
    export_main(["torchrl", root, str(tmp_path / "dump"), "--task", "reach-v3", "--quality", "MR"])
    assert (tmp_path / "dump" / "buffer").is_dir()
    with pytest.raises(SystemExit) as exit_:
        export_main(["hdf5", root, str(tmp_path / "x.hdf5"), "--task", "reach-v3"])
    assert exit_.value.code == 2 and "give --mix NAME" in capsys.readouterr().err


def test_a_whole_mix_exports_with_its_task_ids(tmp_path):
    from srtd_torchrl.data.exchange.cli import export_main
    from tests.train_fixtures import synthetic_mt10_store

    store = synthetic_mt10_store(tmp_path / "store")
    export_main(["hdf5", str(store.root), str(tmp_path / "mix.hdf5"), "--mix", "mr5_rp3_me2"])
    with h5py.File(tmp_path / "mix.hdf5", "r") as f:
        task_id = f["infos/task_id"][:]
        assert sorted(set(task_id)) == list(range(10)) and len(task_id) == 400
        assert len(set(f["infos/episode"][:])) == 40  # episode ids stay unique across the mix


def test_hdf5_import_refuses_what_it_would_have_to_guess(two, tmp_path):
    from srtd_torchrl.errors import DatasetError

    into = DatasetStore(tmp_path / "imported")
    where = dict(store=into, suite="mt10", quality="MR")
    mix = export_hdf5(two, tmp_path / "mix.hdf5")
    with pytest.raises(DatasetError, match=r"mix.hdf5: infos/task_id: holds transitions of 2 tasks \(ids \[0, 1\]\); "
                                           "a dataset is one task: export the mix's datasets one by one"):
        import_hdf5(mix, task="push-v3", **where)
    single = export_hdf5(two[:1], tmp_path / "reach.hdf5")
    with pytest.raises(DatasetError, match="reach.hdf5: infos/task_id: 0, but --task push-v3 is id 1 in mt10"):
        import_hdf5(single, task="push-v3", **where)
    with pytest.raises(DatasetError, match=r"records reward_transform \['relative'\], expected 'scaled'"):
        import_hdf5(single, task="reach-v3", reward_transform="scaled", **where)
    narrow = tmp_path / "narrow.hdf5"
    with h5py.File(narrow, "w") as f:
        f["observations"], f["actions"] = torch.zeros(4, 5).numpy(), torch.zeros(4, 4).numpy()
        f["rewards"], f["terminals"] = torch.zeros(4).numpy(), torch.zeros(4, dtype=torch.bool).numpy()
    with pytest.raises(DatasetError, match="narrow.hdf5: next_observations: missing: the observation after each "
                                           "episode's last step is in no other row"):
        import_hdf5(narrow, task="reach-v3", **where)
    with h5py.File(narrow, "a") as f:
        f["next_observations"] = torch.zeros(4, 5).numpy()
    with pytest.raises(DatasetError, match="narrow.hdf5: observations: 5 wide, but mt10's are 39 wide"):
        import_hdf5(narrow, task="reach-v3", **where)
    assert into.entries() == []  # nothing was written by any refused import


def test_hdf5_import_keeps_the_file_s_reward_transform(store, tmp_path):
    scaled = write_synthetic(store, "reach-v3", "RP", reward_transform="scaled")
    path = export_hdf5([scaled], tmp_path / "scaled.hdf5")
    back = import_hdf5(path, store=DatasetStore(tmp_path / "imported"), suite="mt10", task="reach-v3", quality="RP")
    assert back.metadata.reward_transform == "scaled"


def test_the_env_configuration_of_each_episode_survives_both_round_trips(tmp_path):
    minari = pytest.importorskip("minari")  # noqa: F841
    from tests.train_fixtures import recorded_mt10_store

    recorded = recorded_mt10_store(tmp_path / "store", episodes=2, steps=5)
    source = recorded.load("mt10", "reach-v3", "MR")
    assert "config_index" in source.data.keys()
    into = DatasetStore(tmp_path / "imported")
    back = import_hdf5(export_hdf5([source], tmp_path / "r.hdf5"), store=into, suite="mt10", task="reach-v3",
                       quality="MR")
    assert torch.equal(back.data["config_index"], source.data["config_index"])
    export_minari([source], "srtd/mt10-config-v0", root=tmp_path / "minari")
    back = import_minari("srtd/mt10-config-v0", store=into, suite="mt10", task="reach-v3", quality="RP",
                         root=tmp_path / "minari")
    assert torch.equal(back.data["config_index"], source.data["config_index"])
