"""The optional AirSim backend (``env=drone_airsim``, ``pip install -e ".[airsim]"``).

The same Gymnasium interface as :class:`~srtd_torchrl.envs.drone.env.DroneNavigationEnv`, stepped
against a running AirSim (or Cosys-AirSim) server through the maintained ``cosysairsim``
client (or the older ``airsim``), imported lazily:

* the acceleration command becomes a velocity command ``v + a dt`` held for 0.5 s, with the
  simulation paused between steps (``simPause`` / ``simContinueForTime``);
* lidar points are binned into the same horizontal ray sectors (nearest point per sector, a
  miss reads ``max_range``);
* a collision is a new ``simGetCollisionInfo`` time stamp;
* wind (eq. 2, at the drone's position) is set every step with ``simSetWind``;
* AirSim's NED frame is converted to the suite's frame (x forward, y left, z up):
  ``(x, y, z)_suite = (x, -y, -z)_NED``.

Start and goal positions come from the same configurations as the embedded suite, so the
AirSim level must use the suite's room coordinates (a 20 m x 20 m room centred at the origin).
Without a server, construction fails with the address it tried.

Example:
    >>> ned_to_suite([1.0, 2.0, -3.0]).tolist()
    [1.0, -2.0, 3.0]
    >>> bin_lidar(np.array([[2.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), rays=4, max_range=8.0).tolist()
    [2.0, 1.0, 8.0, 8.0]
"""

from __future__ import annotations

import math
import os
from typing import Any

import gymnasium as gym
import numpy as np

from srtd_torchrl.envs.drone.env import DroneNavigationEnv
from srtd_torchrl.errors import EnvError

STEP_SECONDS = 0.5


def ned_to_suite(vector: Any) -> np.ndarray:
    """AirSim's north-east-down to the suite's x-forward, y-left, z-up (its own inverse)."""
    v = np.asarray(vector, dtype=np.float64)
    return np.array([v[..., 0], -v[..., 1], -v[..., 2]]).T if v.ndim > 1 else np.array([v[0], -v[1], -v[2]])


suite_to_ned = ned_to_suite


def acceleration_to_velocity(velocity: np.ndarray, acceleration: np.ndarray, dt: float = STEP_SECONDS) -> np.ndarray:
    """The velocity command that realises ``acceleration`` over ``dt`` from ``velocity``."""
    return np.asarray(velocity, dtype=np.float64) + np.asarray(acceleration, dtype=np.float64) * dt


def bin_lidar(points: np.ndarray, *, rays: int, max_range: float) -> np.ndarray:
    """Nearest horizontal distance per sector of ``2 pi / rays`` (sector k centred at angle ``2 pi k / rays``)."""
    readings = np.full(rays, float(max_range))
    if len(points) == 0:
        return readings
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    angle = np.mod(np.arctan2(points[:, 1], points[:, 0]) + math.pi / rays, 2 * math.pi)
    sector = np.minimum((angle // (2 * math.pi / rays)).astype(int), rays - 1)
    distance = np.hypot(points[:, 0], points[:, 1])
    for k, d in zip(sector, distance, strict=True):
        readings[k] = min(readings[k], d)
    return np.minimum(readings, max_range)


def _client_module():
    try:
        import cosysairsim as airsim
    except ImportError:
        try:
            import airsim
        except ImportError:
            raise EnvError("env=drone_airsim", "airsim", 'needs an AirSim client: pip install -e ".[airsim]"') from None
    return airsim


class AirSimDroneEnv(gym.Env):
    """A drone task on an AirSim server; spaces, observation and reward as the embedded envs.

    Keyword Args:
        address: the server's host (default: ``$SRTD_AIRSIM_ADDRESS`` or 127.0.0.1).
        port: the server's RPC port (default: ``$SRTD_AIRSIM_PORT`` or 41451).
        timeout: seconds to wait for the server.
        vehicle: AirSim vehicle name; ``lidar``: its lidar sensor name.
        (the rest as :class:`DroneNavigationEnv`)
    """

    metadata = {"render_modes": []}

    def __init__(self, task: str, *, task_id: int, num_tasks: int, max_episode_steps: int = 200,
                 reward_transform: str = "raw", benchmark_seed: int = 0, address: str | None = None,
                 port: int | None = None, timeout: float = 10.0, vehicle: str = "", lidar: str = "") -> None:
        address = address or os.environ.get("SRTD_AIRSIM_ADDRESS", "127.0.0.1")
        port = int(port or os.environ.get("SRTD_AIRSIM_PORT", 41451))
        # The embedded env provides the configurations, spaces and reward bookkeeping.
        self.embedded = DroneNavigationEnv(task, task_id=task_id, num_tasks=num_tasks,
                                           max_episode_steps=max_episode_steps, reward_transform=reward_transform,
                                           benchmark_seed=benchmark_seed)
        self.observation_space, self.action_space = self.embedded.observation_space, self.embedded.action_space
        self.airsim, self.vehicle, self.lidar_name = _client_module(), vehicle, lidar
        try:
            self.client = self.airsim.MultirotorClient(ip=address, port=port, timeout_value=timeout)
            self.client.confirmConnection()
        except Exception as err:  # the RPC client raises transport-specific errors
            raise EnvError(f"{address}:{port}", "airsim", f"no AirSim server answered ({type(err).__name__}: {err})"
                           ) from None
        self._collision_stamp = 0

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        kinematics = self.client.getMultirotorState(vehicle_name=self.vehicle).kinematics_estimated
        p, v = kinematics.position, kinematics.linear_velocity
        return ned_to_suite([p.x_val, p.y_val, p.z_val]), ned_to_suite([v.x_val, v.y_val, v.z_val])

    def _observation(self, action: np.ndarray) -> np.ndarray:
        position, velocity = self._state()
        sim = self.embedded.sim
        cloud = np.asarray(self.client.getLidarData(lidar_name=self.lidar_name, vehicle_name=self.vehicle).point_cloud)
        points = ned_to_suite(cloud.reshape(-1, 3)) if cloud.size >= 3 else np.zeros((0, 3))
        lidar = bin_lidar(points, rays=sim.rays, max_range=sim.max_range) / sim.max_range
        return np.concatenate([lidar, position, velocity, sim.attitude(action),
                               self.embedded.goal - position]).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        _, info = self.embedded.reset(seed=seed, options=options)
        start = self.embedded.sim.position  # the configuration's start, as the embedded env placed it
        client, airsim = self.client, self.airsim
        client.reset()
        client.enableApiControl(True, vehicle_name=self.vehicle)
        client.armDisarm(True, vehicle_name=self.vehicle)
        x, y, z = suite_to_ned(start)
        client.simSetVehiclePose(airsim.Pose(airsim.Vector3r(x, y, z), airsim.Quaternionr()), True,
                                 vehicle_name=self.vehicle)
        client.simPause(True)
        self._collision_stamp = client.simGetCollisionInfo(vehicle_name=self.vehicle).time_stamp
        return self._observation(np.zeros(3)), info

    def step(self, action: np.ndarray):
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        position, velocity = self._state()
        goal = self.embedded.goal
        before = float(np.linalg.norm(position - goal))
        wind = self.embedded.sim.wind(position)
        self.client.simSetWind(self.airsim.Vector3r(*suite_to_ned(wind)))
        command = suite_to_ned(acceleration_to_velocity(velocity, self.embedded.sim.max_acceleration * action))
        self.client.moveByVelocityAsync(*command, duration=STEP_SECONDS, vehicle_name=self.vehicle)
        self.client.simContinueForTime(STEP_SECONDS)
        collision = self.client.simGetCollisionInfo(vehicle_name=self.vehicle)
        collided = collision.has_collided and collision.time_stamp != self._collision_stamp
        self._collision_stamp = collision.time_stamp
        position, _ = self._state()
        after = float(np.linalg.norm(position - goal))
        reward, truncated, info = self.embedded.account(before, after, collided)
        return self._observation(action), reward, False, truncated, info
