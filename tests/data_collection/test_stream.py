import pytest
import torch
from tensordict import TensorDict

from data_collection.stream import EpisodeStream
from srtd_torchrl.errors import DatasetError


def episode(length, value):
    return TensorDict({"x": torch.full((length,), float(value)), "next": {"y": torch.zeros(length, 1)}},
                      batch_size=[length])


def test_chunks_append_in_order_and_keep_batch_sizes(tmp_path):
    stream = EpisodeStream(tmp_path)
    assert stream.append([episode(3, 0), episode(1, 1)]) == 1
    assert stream.append([episode(2, 2)]) == 2
    episodes = stream.episodes()
    assert [e.batch_size[0] for e in episodes] == [3, 1, 2]
    assert [float(e["x"][0]) for e in episodes] == [0.0, 1.0, 2.0]
    assert episodes[0]["next", "y"].shape == (3, 1)


def test_truncate_drops_chunks_written_after_a_checkpoint(tmp_path):
    stream = EpisodeStream(tmp_path)
    for i in range(3):
        stream.append([episode(2, i)])
    (tmp_path / ".chunk_000003.pt.tmp-1").write_bytes(b"half")
    stream.truncate(1)
    assert len(stream.chunks()) == 1 and len(list(tmp_path.iterdir())) == 1


def test_damaged_chunk_names_the_file(tmp_path):
    stream = EpisodeStream(tmp_path)
    stream.append([episode(2, 0)])
    stream.chunks()[0].write_bytes(b"garbage")
    with pytest.raises(DatasetError, match="chunk_000000.pt: unreadable stream chunk"):
        stream.episodes()
