"""Reward transforms applied to the environment's raw reward.

The paper trains on *relative* rewards (appendix A.1): Meta-World's reward divided by 10, then
the difference between successive steps. The raw reward is always kept next to the
transformed one (``info["raw_reward"]`` in the env, ``("next", "env_reward")`` in datasets).

Example:
    >>> t = make_reward_transform("relative")
    >>> t.reset()
    >>> [round(t(r), 3) for r in (1.0, 3.0, 2.0)]
    [0.1, 0.2, -0.1]
"""

from __future__ import annotations

from typing import Protocol

from srtd_torchrl.errors import EnvError

REWARD_TRANSFORMS = ("raw", "scaled", "relative")
REWARD_SCALE = 10.0  # paper README: "Meta-World reward divided by 10"


class RewardTransform(Protocol):
    """Maps raw rewards of one episode, in order, to training rewards."""

    name: str

    def reset(self) -> None:
        """Start a new episode."""

    def __call__(self, raw_reward: float) -> float:
        """Transform the next raw reward of the current episode."""


class RawReward:
    """The environment's reward unchanged."""

    name = "raw"

    def reset(self) -> None:
        pass

    def __call__(self, raw_reward: float) -> float:
        return float(raw_reward)


class ScaledReward:
    """The raw reward divided by :data:`REWARD_SCALE`."""

    name = "scaled"

    def reset(self) -> None:
        pass

    def __call__(self, raw_reward: float) -> float:
        return float(raw_reward) / REWARD_SCALE


class RelativeReward:
    """Scaled reward minus the previous step's scaled reward (the paper's default).

    The reward "before" the first step is taken as 0, so the relative rewards of an
    episode telescope: their sum equals the last step's scaled reward.
    """

    name = "relative"

    def __init__(self) -> None:
        self._previous = 0.0

    def reset(self) -> None:
        self._previous = 0.0

    def __call__(self, raw_reward: float) -> float:
        scaled = float(raw_reward) / REWARD_SCALE
        relative = scaled - self._previous
        self._previous = scaled
        return relative


_TRANSFORMS = {"raw": RawReward, "scaled": ScaledReward, "relative": RelativeReward}


def make_reward_transform(name: str) -> RewardTransform:
    """Build the reward transform called ``name`` (one of :data:`REWARD_TRANSFORMS`)."""
    try:
        return _TRANSFORMS[name]()
    except KeyError:
        raise EnvError(
            "reward transform", "reward_transform", f"got {name!r}, expected one of {REWARD_TRANSFORMS}"
        ) from None
