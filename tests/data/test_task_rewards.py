import pytest
import torch

from srtd_torchrl.data import load_mix
from srtd_torchrl.data.named_mixes import named_mix
from srtd_torchrl.data.task_rewards import task_rewards
from srtd_torchrl.errors import DatasetError
from tests.train_fixtures import recorded_mt10_store, synthetic_mt10_store


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    return recorded_mt10_store(tmp_path_factory.mktemp("recorded") / "data", episodes=2, steps=8)


def test_each_transitions_own_column_is_its_stored_reward_and_the_result_is_cached(recorded):
    mix = load_mix(recorded, named_mix("mr10"), suite="mt10")
    rewards = task_rewards(mix, progress=False)
    assert rewards.shape == (mix.data.shape[0], 10)
    own = rewards.gather(-1, mix.data["task_id"].unsqueeze(-1))
    torch.testing.assert_close(own, mix.data["next", "reward"], rtol=1e-5, atol=1e-6)
    caches = sorted(recorded.root.rglob("task_rewards-*.pt"))
    assert len(caches) == 10
    stamps = [c.stat().st_mtime_ns for c in caches]
    torch.testing.assert_close(task_rewards(mix, progress=False), rewards)
    assert [c.stat().st_mtime_ns for c in caches] == stamps  # read back, not recomputed


def test_a_damaged_cache_is_recomputed(recorded):
    mix = load_mix(recorded, named_mix("mr10"), suite="mt10")
    expected = task_rewards(mix, progress=False)
    cache = sorted(recorded.root.rglob("task_rewards-*.pt"))[0]
    cache.write_bytes(b"not a tensor")
    torch.testing.assert_close(task_rewards(mix, progress=False), expected)


def test_datasets_without_config_index_are_named(tmp_path):
    store = synthetic_mt10_store(tmp_path / "data", mix="mr10")
    mix = load_mix(store, named_mix("mr10"), suite="mt10")
    with pytest.raises(DatasetError, match=r"reach-v3/MR/data: config_index: missing.*re-collect"):
        task_rewards(mix, progress=False)
