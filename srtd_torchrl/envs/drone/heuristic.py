"""A goal-seeking controller with lidar repulsion: the drone suite's scripted behaviour policy.

``a = kp * (goal - p) - kd * v + repulsion``, where each lidar ray closer than ``safe`` pushes
away along its direction. It plays the role of Meta-World's scripted policies for
``behavior=scripted`` (with graded noise added by the collector). It is not an optimal pilot:
gates and pyramids defeat it often, which is what graded quality needs.

Example:
    >>> import numpy as np
    >>> obs = np.zeros(28, np.float32); obs[:16] = 1.0; obs[25:28] = [3.0, 0.0, 0.0]
    >>> bool(goal_seeking_action(obs, rays=16)[0] > 0)
    True
"""

from __future__ import annotations

import math

import numpy as np


def goal_seeking_action(obs: np.ndarray, *, rays: int = 16, kp: float = 0.8, kd: float = 0.5, safe: float = 0.15,
                        push: float = 2.0) -> np.ndarray:
    """Acceleration command in ``[-1, 1]^3`` for the observation layout of the drone envs."""
    lidar = obs[:rays]
    velocity = obs[rays + 3: rays + 6]
    to_goal = obs[rays + 9: rays + 12]
    command = kp * to_goal - kd * velocity
    for k, reading in enumerate(lidar):
        if reading < safe:
            angle = 2 * math.pi * k / rays
            command[:2] -= push * (safe - reading) / safe * np.array([math.cos(angle), math.sin(angle)])
    return np.clip(command, -1.0, 1.0).astype(np.float32)
