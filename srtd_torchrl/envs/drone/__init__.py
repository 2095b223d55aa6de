"""The drone-navigation suite (appendix A.2): an embedded MuJoCo simulator and an optional AirSim backend."""

from srtd_torchrl.envs.drone.env import DRONE_TASKS, DroneNavigationEnv
from srtd_torchrl.envs.drone.maps import MAPS, DroneMap, build_map

__all__ = ["DRONE_TASKS", "MAPS", "DroneMap", "DroneNavigationEnv", "build_map"]
