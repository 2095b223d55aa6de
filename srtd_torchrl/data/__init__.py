"""The dataset format, the store, mixes and replay buffers over them."""

from srtd_torchrl.data.buffer import make_mix_buffer
from srtd_torchrl.data.dataset import (
    Dataset,
    episodes_to_tensordict,
    load_dataset,
    remove_stale_temporaries,
    write_dataset,
)
from srtd_torchrl.data.format import FIELDS, FORMAT_VERSION, QUALITIES, Field
from srtd_torchrl.data.metadata import BehaviorPolicy, DatasetMetadata
from srtd_torchrl.data.mix import MixSpec
from srtd_torchrl.data.mix_data import MixData, load_mix
from srtd_torchrl.data.quality import episode_discounted_return
from srtd_torchrl.data.samplers import WINDOW_MASK, WindowSampler, episode_bounds
from srtd_torchrl.data.store import DatasetStore, StoreEntry, format_listing

__all__ = [
    "FIELDS",
    "FORMAT_VERSION",
    "QUALITIES",
    "WINDOW_MASK",
    "BehaviorPolicy",
    "Dataset",
    "DatasetMetadata",
    "DatasetStore",
    "Field",
    "MixData",
    "MixSpec",
    "StoreEntry",
    "WindowSampler",
    "episode_bounds",
    "episode_discounted_return",
    "episodes_to_tensordict",
    "format_listing",
    "load_dataset",
    "load_mix",
    "make_mix_buffer",
    "remove_stale_temporaries",
    "write_dataset",
]
