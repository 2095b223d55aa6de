import pytest
import torch
from torchrl.data import TensorDictReplayBuffer

from srtd_torchrl.data import WINDOW_MASK, load_mix, make_mix_buffer
from srtd_torchrl.data.named_mixes import named_mix
from srtd_torchrl.envs import get_suite
from srtd_torchrl.errors import MixError
from tests.conftest import write_synthetic


@pytest.fixture
def mix(store):
    spec = named_mix("mr5_me5")
    for i, (task, quality) in enumerate(spec.assign(get_suite("mt10").tasks).items()):
        write_synthetic(store, task, quality, episodes=3, lengths=(6, 2, 9), seed=i)
    return load_mix(store, spec)


def test_transition_sampling_is_a_torchrl_buffer_over_memmap(mix, tmp_path):
    rb = make_mix_buffer(mix, batch_size=32, seed=0, scratch_dir=tmp_path / "scratch")
    assert isinstance(rb, TensorDictReplayBuffer) and len(rb) == 170
    assert any((tmp_path / "scratch").rglob("*.memmap"))
    batch = rb.sample()
    assert batch["observation"].shape == (32, 39) and batch["next", "reward"].shape == (32, 1)
    assert batch["quality"].shape == (32, 1)


def test_same_seed_same_batches_other_seed_other_batches(mix):
    a = make_mix_buffer(mix, batch_size=16, sampling="window", past=2, future=2, seed=3)
    b = make_mix_buffer(mix, batch_size=16, sampling="window", past=2, future=2, seed=3)
    c = make_mix_buffer(mix, batch_size=16, sampling="window", past=2, future=2, seed=4)
    first, second, other = a.sample(), b.sample(), c.sample()
    assert torch.equal(first["observation"], second["observation"])
    assert not torch.equal(first["observation"], other["observation"])


@pytest.mark.parametrize("past, future", [(4, 4), (2, 3), (0, 1), (8, 8)])
def test_windows_never_cross_episodes_and_mask_marks_outside_positions(mix, past, future):
    rb = make_mix_buffer(mix, batch_size=170, sampling="window", past=past, future=future, seed=0)
    batch = torch.cat([rb.sample() for _ in range(4)])
    assert batch.batch_size == (680, past + future)
    centre = batch[:, past]
    same_episode = batch["global_episode"] == centre["global_episode"].unsqueeze(-1)
    assert same_episode.all()
    offset = torch.arange(-past, future)
    expected_mask = (centre["step_count"].unsqueeze(-1) + offset >= 0) & (
        centre["step_count"].unsqueeze(-1) + offset < episode_lengths(mix)[centre["global_episode"]].unsqueeze(-1)
    )
    assert torch.equal(batch[WINDOW_MASK], expected_mask)
    inside = batch[WINDOW_MASK]
    steps = batch["step_count"]
    assert torch.equal(steps[inside], (centre["step_count"].unsqueeze(-1) + offset)[inside])


def episode_lengths(mix):
    return torch.bincount(mix.data["global_episode"])


def test_every_transition_is_reachable_as_a_window_centre(mix):
    rb = make_mix_buffer(mix, batch_size=170, sampling="window", past=4, future=4, seed=0)
    seen = torch.zeros(170, dtype=torch.bool)
    for _ in range(40):
        seen[rb.sample()["index"][:, 4]] = True
    assert seen.all()


def test_batch_larger_than_the_data_and_unknown_sampling_are_refused(mix):
    with pytest.raises(MixError, match="batch_size: got 171, expected 1..170"):
        make_mix_buffer(mix, batch_size=171)
    with pytest.raises(MixError, match="sampling: got 'slice'"):
        make_mix_buffer(mix, batch_size=8, sampling="slice")
