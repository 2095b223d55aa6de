"""The embedded quadcopter simulator: a holonomic MuJoCo body in a map, with lidar and wind.

Model (documented choices): the drone is a 0.2 m sphere of 1 kg on three slide joints; a 3-D
acceleration command ``a`` (in ``[-1, 1]^3`` times ``max_acceleration``) is applied by motors
as the force ``m a`` for one env step (0.5 s = ``substeps`` physics steps); gravity is
compensated by the body (MuJoCo ``gravcomp``); drag is the joints' damping ``c`` (``-c v``).
Wind is an **air velocity** ``w`` entering through the same drag, i.e. the extra force
``c w`` (set every sub-step through ``xfrc_applied``, which persists in MuJoCo). Collisions are
checked after every physics sub-step; on a collision the step ends there, the drone is put
back where the step started and stopped. Rangefinders (a horizontal ring) are disabled during
sub-steps and read once at the end; a ray that hits nothing reads ``max_range``. Goals are
sites, which rays ignore. Roll and pitch are the tilt a quadcopter needs for the commanded
horizontal acceleration (``atan2(a, g)``); yaw stays 0.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from srtd_torchrl.envs.drone.maps import HALF, HEIGHT, DroneMap

MASS = 1.0
RADIUS = 0.2
GRAVITY = 9.81
SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


def model_xml(world: DroneMap, *, rays: int, max_range: float, damping: float, timestep: float) -> str:
    """The MJCF of ``world`` with the drone, its lidar ring and a goal site."""
    obstacles = "\n".join(
        f'<geom name="box{i}" type="box" pos="{c[0]} {c[1]} {c[2]}" size="{h[0]} {h[1]} {h[2]}" rgba=".6 .6 .7 1"/>'
        for i, (c, h) in enumerate(world.boxes)
    )
    sites = "\n".join(
        f'<site name="ray{k}" pos="0 0 0" size="0.01" '
        f'zaxis="{math.cos(2 * math.pi * k / rays):.6f} {math.sin(2 * math.pi * k / rays):.6f} 0"/>'
        for k in range(rays)
    )
    sensors = "\n".join(f'<rangefinder name="lidar{k}" site="ray{k}" cutoff="{max_range}"/>' for k in range(rays))
    return f"""
<mujoco model="drone-{world.name}">
  <option timestep="{timestep}" gravity="0 0 {-GRAVITY}"/>
  <worldbody>
    <geom name="floor" type="plane" pos="0 0 0" size="{HALF} {HALF} 0.1" rgba=".85 .85 .8 1"/>
    <geom name="ceiling" type="box" pos="0 0 {HEIGHT + 0.05}" size="{HALF} {HALF} 0.05" rgba="1 1 1 0.1"/>
    {obstacles}
    <body name="drone" pos="0 0 1" gravcomp="1">
      <joint name="x" type="slide" axis="1 0 0" damping="{damping}"/>
      <joint name="y" type="slide" axis="0 1 0" damping="{damping}"/>
      <joint name="z" type="slide" axis="0 0 1" damping="{damping}"/>
      <geom name="drone" type="sphere" size="{RADIUS}" mass="{MASS}" rgba=".9 .2 .1 1"/>
      {sites}
    </body>
    <site name="goal" pos="0 0 1" size="0.3" rgba=".1 .8 .2 .5"/>
  </worldbody>
  <actuator>
    <motor joint="x" gear="1"/><motor joint="y" gear="1"/><motor joint="z" gear="1"/>
  </actuator>
  <sensor>{sensors}</sensor>
</mujoco>"""


def vortex_wind(position: np.ndarray, *, scale: float, core: float = 0.5) -> np.ndarray:
    """Appendix eq. (2): ``scale * [y, -x, 0] / r``, with ``r`` floored at ``core`` so it is 0 at the origin."""
    x, y = float(position[0]), float(position[1])
    r = max(math.hypot(x, y), core)
    return scale * np.array([y / r, -x / r, 0.0])


class DroneSimulator:
    """The MuJoCo model of one map and the stepping rules above."""

    def __init__(self, world: DroneMap, *, rays: int = 16, max_range: float = 8.0, damping: float = 0.6,
                 max_acceleration: float = 3.0, step_seconds: float = 0.5, substeps: int = 10,
                 wind_scale: float = 0.0) -> None:
        self.world, self.rays, self.max_range = world, rays, max_range
        self.damping, self.max_acceleration, self.wind_scale = damping, max_acceleration, wind_scale
        self.substeps = substeps
        self.model = mujoco.MjModel.from_xml_string(model_xml(world, rays=rays, max_range=max_range, damping=damping,
                                                              timestep=step_seconds / substeps))
        self.data = mujoco.MjData(self.model)
        self.drone_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "drone")
        self.drone_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "drone")
        self.goal_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "goal")
        self.base = self.model.body_pos[self.drone_body].copy()

    @property
    def position(self) -> np.ndarray:
        return self.base + self.data.qpos[:3]

    @property
    def velocity(self) -> np.ndarray:
        return self.data.qvel[:3].copy()

    def reset(self, position: np.ndarray, goal: np.ndarray) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:3] = np.asarray(position) - self.base
        self.set_goal(goal)
        mujoco.mj_forward(self.model, self.data)

    def set_goal(self, goal: np.ndarray) -> None:
        self.model.site_pos[self.goal_site] = goal

    def wind(self, position: np.ndarray) -> np.ndarray:
        return vortex_wind(position, scale=self.wind_scale) if self.wind_scale else np.zeros(3)

    def step(self, action: np.ndarray) -> bool:
        """Apply the acceleration command for one env step; returns whether the drone collided."""
        start_qpos = self.data.qpos.copy()
        self.data.ctrl[:] = MASS * self.max_acceleration * np.clip(action, -1.0, 1.0)
        self.model.opt.disableflags |= SENSOR_OFF
        collided = False
        for _ in range(self.substeps):
            self.data.xfrc_applied[self.drone_body, :3] = self.damping * self.wind(self.position)
            mujoco.mj_step(self.model, self.data)
            if self._touching():
                collided = True
                break
        self.model.opt.disableflags &= ~SENSOR_OFF
        if collided:
            self.data.qpos[:] = start_qpos
            self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        return collided

    def _touching(self) -> bool:
        n = self.data.ncon
        if n == 0:
            return False
        geom1, geom2 = self.data.contact.geom1[:n], self.data.contact.geom2[:n]
        return bool(np.any((geom1 == self.drone_geom) | (geom2 == self.drone_geom)))

    def lidar(self) -> np.ndarray:
        """Distances of the ray ring, a miss read as ``max_range``."""
        reading = self.data.sensordata[: self.rays].copy()
        return np.where(reading < 0, self.max_range, reading)

    def attitude(self, action: np.ndarray) -> np.ndarray:
        a = self.max_acceleration * np.clip(action, -1.0, 1.0)
        return np.array([math.atan2(-a[1], GRAVITY), math.atan2(a[0], GRAVITY), 0.0])
