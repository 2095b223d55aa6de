import pytest

from srtd_torchrl.envs.rewards import REWARD_TRANSFORMS, make_reward_transform
from srtd_torchrl.errors import EnvError

RAW = [2.0, 5.0, 4.0, 10.0]


def run(name, rewards):
    transform = make_reward_transform(name)
    transform.reset()
    return [transform(r) for r in rewards]


def test_raw_is_identity():
    assert run("raw", RAW) == RAW


def test_scaled_divides_by_ten():
    assert run("scaled", RAW) == pytest.approx([0.2, 0.5, 0.4, 1.0])


def test_relative_is_difference_of_scaled_rewards_from_zero():
    assert run("relative", RAW) == pytest.approx([0.2, 0.3, -0.1, 0.6])


def test_relative_sums_to_last_scaled_reward():
    assert sum(run("relative", RAW)) == pytest.approx(RAW[-1] / 10)


def test_relative_restarts_at_reset():
    transform = make_reward_transform("relative")
    transform.reset()
    transform(7.0)
    transform.reset()
    assert transform(3.0) == pytest.approx(0.3)


def test_unknown_transform_names_choices():
    with pytest.raises(EnvError, match="expected one of"):
        make_reward_transform("log")


def test_every_listed_transform_builds():
    assert {make_reward_transform(n).name for n in REWARD_TRANSFORMS} == set(REWARD_TRANSFORMS)
