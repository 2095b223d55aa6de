import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage

from srtd_torchrl.data.packed_storage import PackedMemmapStorage


def data(n=50, seed=0):
    g = torch.Generator().manual_seed(seed)
    return TensorDict({
        "observation": torch.randn(n, 5, generator=g), "task_id": torch.randint(0, 3, (n,), generator=g),
        "image": torch.randn(n, 2, 3, generator=g),
        "next": {"observation": torch.randn(n, 5, generator=g), "reward": torch.randn(n, 1, generator=g),
                 "done": torch.rand(n, 1, generator=g) < 0.2},
    }, [n])


def filled(cls, td):
    storage = cls(td.shape[0])
    storage.set(torch.arange(td.shape[0]), td)
    return storage


@pytest.mark.parametrize("index", [torch.tensor([7, 0, 49, 7]), torch.arange(40).view(8, 5) % 13,
                                   torch.tensor([-1, 3, -50]), torch.tensor(4)],
                         ids=["transitions", "windows", "negative", "scalar"])
def test_batches_equal_the_memmap_storages(index):
    td = data()
    packed, reference = filled(PackedMemmapStorage, td), filled(LazyMemmapStorage, td)
    got, expected = packed.get(index), reference.get(index)
    assert got.batch_size == expected.batch_size == index.shape
    assert set(got.keys(True, True)) == set(expected.keys(True, True))
    for key in expected.keys(True, True):
        assert got[key].dtype == expected[key].dtype, key
        assert torch.equal(got[key], expected[key]), key


def test_a_write_after_a_read_is_seen():
    td = data()
    storage = filled(PackedMemmapStorage, td)
    storage.get(torch.tensor([0]))
    storage.set(torch.tensor([0]), data(n=1, seed=5))
    assert torch.equal(storage.get(torch.tensor([0]))["observation"], data(n=1, seed=5)["observation"])


def test_other_indices_read_the_memmap():
    td = data()
    storage = filled(PackedMemmapStorage, td)
    assert torch.equal(storage.get(slice(2, 4))["task_id"], td["task_id"][2:4])
