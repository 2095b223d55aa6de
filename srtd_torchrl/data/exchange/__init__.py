"""Datasets to and from other libraries: Minari, D4RL-style HDF5 and TorchRL replay-buffer dumps."""

from srtd_torchrl.data.exchange.episodes import split_episodes
from srtd_torchrl.data.exchange.hdf5 import export_hdf5, import_hdf5
from srtd_torchrl.data.exchange.minari_io import export_minari, import_minari, minari_replay_buffer
from srtd_torchrl.data.exchange.replay_dump import export_replay_buffer

__all__ = ["export_hdf5", "export_minari", "export_replay_buffer", "import_hdf5", "import_minari",
           "minari_replay_buffer", "split_episodes"]
