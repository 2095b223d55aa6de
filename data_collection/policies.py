"""Behaviour policies: Meta-World's scripted experts with graded Gaussian action noise, and SB3 agents.

Example:
    >>> from srtd_torchrl.envs import get_suite
    >>> env = get_suite("mt10").make_env("reach-v3", max_episode_steps=5)
    >>> policy = ScriptedPolicy("reach-v3", noise=0.3, seed=0)
    >>> obs, _ = env.reset(seed=0)
    >>> policy(obs).shape
    (4,)
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from srtd_torchrl.errors import EnvError

CLIPPING_WARNING = r"Constant\(s\) may be too high"  # Meta-World's, at every step whose response leaves [-1, 1]


def _without_clipping_warning(get_action):
    """Meta-World's controller, silent about the clipping the env does by design (the warning said nothing to a
    user and broke the progress bars' lines)."""
    def act(observation):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=CLIPPING_WARNING, category=UserWarning)
            return get_action(observation)

    return act


def scripted_expert(task: str):
    """The scripted controller of ``task``: Meta-World's own policy, or the drone suite's goal seeker."""
    from metaworld.policies import ENV_POLICY_MAP

    from srtd_torchrl.envs.drone.env import DRONE_TASKS
    from srtd_torchrl.envs.drone.heuristic import goal_seeking_action

    if task in ENV_POLICY_MAP:
        return _without_clipping_warning(ENV_POLICY_MAP[task]().get_action)
    if task in DRONE_TASKS:
        return goal_seeking_action
    raise EnvError("behavior=scripted", "task", f"no scripted policy for {task!r}")


class ScriptedPolicy:
    """A scripted controller for ``task`` plus ``N(0, noise^2)`` action noise, clipped to [-1, 1].

    With ``correlation`` ``rho > 0`` the noise is an AR(1) process over the policy's steps,
    ``n_t = rho n_{t-1} + sqrt(1 - rho^2) noise eps_t``: the same spread at every step, but a
    deviation that persists for about ``1 / (1 - rho)`` steps, as a policy's own mistakes do,
    where i.i.d. noise changes direction every step. The collection makes a policy per episode,
    so the process starts afresh with each one (a level's scoring runs its episodes with one).

    Args:
        task: a Meta-World ``-v3`` task name.

    Keyword Args:
        noise: standard deviation of the added noise (0: the scripted expert itself).
        seed: seed of the noise.
        correlation: ``rho`` in [0, 1): 0 gives i.i.d. noise.
    """

    def __init__(self, task: str, *, noise: float, seed: int, correlation: float = 0.0) -> None:
        if not 0.0 <= correlation < 1.0:
            raise ValueError(f"correlation: got {correlation}, expected 0 <= correlation < 1")
        self.expert = scripted_expert(task)
        self.noise, self.correlation = float(noise), float(correlation)
        self.rng = np.random.default_rng(seed)
        self._previous: np.ndarray | None = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        action = np.asarray(self.expert(obs), dtype=np.float32)
        if self.noise > 0:
            draw = self.noise * self.rng.standard_normal(action.shape).astype(np.float32)
            if self.correlation and self._previous is not None:
                draw = self.correlation * self._previous + np.sqrt(1.0 - self.correlation ** 2) * draw
            self._previous = draw.astype(np.float32)
            action = action + self._previous
        return np.clip(action, -1.0, 1.0)


class SB3Policy:
    """A saved Stable-Baselines3 SAC policy as a callable.

    Args:
        path: the ``.zip`` written by ``model.save``.

    Keyword Args:
        deterministic: use the mean action (evaluation) or sample (data collection).
        seed: seed of the action sampling.
    """

    def __init__(self, path: str | Path, *, deterministic: bool, seed: int) -> None:
        import torch
        from stable_baselines3 import SAC

        self.model = SAC.load(str(path), device="cpu")
        self.deterministic = deterministic
        self.generator = torch.Generator().manual_seed(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        import torch

        if self.deterministic:
            action, _ = self.model.predict(obs, deterministic=True)
            return action
        # SB3 samples with torch's global RNG; fork it so each policy's samples are seeded.
        with torch.random.fork_rng():
            torch.manual_seed(int(torch.randint(0, 2**31 - 1, (1,), generator=self.generator)))
            action, _ = self.model.predict(obs, deterministic=False)
        return action
