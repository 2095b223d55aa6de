"""d3rlpy reads the HDF5 export as the same episodes, value by value (runs where d3rlpy is installed).

d3rlpy 2.8 pins gymnasium 1.0, below this stack's 1.4, so it is not in the ``dev`` extra; to run
this test: ``pip install --no-deps d3rlpy==2.8.1 gym==0.26.2 gym-notices structlog colorama
dataclasses-json 'marshmallow<4' typing-inspect mypy-extensions click`` (it imports and reads
datasets under gymnasium 1.4).
"""

import numpy as np
import pytest

from srtd_torchrl.data import load_dataset
from srtd_torchrl.data.exchange import export_hdf5
from srtd_torchrl.data.exchange.episodes import split_episodes
from tests.conftest import write_synthetic

d3rlpy = pytest.importorskip("d3rlpy")
h5py = pytest.importorskip("h5py")


def test_d3rlpy_reads_every_episode_of_the_hdf5_export(store, tmp_path):
    first = write_synthetic(store, "reach-v3", "MR", episodes=3)
    second = write_synthetic(store, "push-v3", "ME", episodes=2, seed=5)
    second.data["next", "terminated"][6] = True  # the first push episode ends in a terminal state
    second.data["next", "truncated"][6] = False
    second = load_dataset(second.path, verify_checksum=False)
    path = export_hdf5([first, second], tmp_path / "mix.hdf5")
    with h5py.File(path, "r") as f:
        dataset = d3rlpy.dataset.MDPDataset(
            observations=f["observations"][:], actions=f["actions"][:], rewards=f["rewards"][:],
            terminals=f["terminals"][:], timeouts=f["timeouts"][:])
    ours = [episode for source in (first, second) for episode in split_episodes(source.data)]
    assert len(dataset.episodes) == len(ours) == 5
    for theirs, episode in zip(dataset.episodes, ours, strict=True):
        np.testing.assert_array_equal(theirs.observations, episode["observation"].numpy())
        np.testing.assert_array_equal(theirs.actions, episode["action"].numpy())
        np.testing.assert_array_equal(theirs.rewards, episode["next", "reward"].numpy())
        assert bool(theirs.terminated) == bool(episode["next", "terminated"][-1])
    assert [bool(e.terminated) for e in dataset.episodes] == [False, False, False, True, False]
    # d3rlpy keeps a terminal episode's last step as a transition, and a timed-out one's as a next state only
    assert dataset.transition_count == 33 - 4
