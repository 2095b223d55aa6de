import os
import socket

import numpy as np
import pytest

from srtd_torchrl.envs.drone.airsim_backend import acceleration_to_velocity, bin_lidar, ned_to_suite, suite_to_ned
from srtd_torchrl.errors import EnvError


def test_ned_conversion_flips_y_and_z_and_is_its_own_inverse():
    v = np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(ned_to_suite(v), [1.0, -2.0, -3.0])
    np.testing.assert_array_equal(suite_to_ned(ned_to_suite(v)), v)
    np.testing.assert_array_equal(ned_to_suite(np.stack([v, 2 * v])), [[1.0, -2.0, -3.0], [2.0, -4.0, -6.0]])


def test_acceleration_becomes_the_velocity_command_over_half_a_second():
    np.testing.assert_allclose(acceleration_to_velocity(np.array([1.0, 0, 0]), np.array([2.0, -2.0, 0])), [2.0, -1.0, 0])


def test_lidar_points_are_binned_into_ray_sectors_nearest_first():
    points = np.array([[3.0, 0.1, 0.0], [1.5, -0.1, 0.4], [0.0, -4.0, 0.0], [-1.0, 0.0, 0.0]])
    np.testing.assert_allclose(bin_lidar(points, rays=4, max_range=8.0), [np.hypot(1.5, 0.1), 8.0, 1.0, 4.0])
    assert bin_lidar(np.zeros((0, 3)), rays=3, max_range=5.0).tolist() == [5.0, 5.0, 5.0]


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_without_a_server_the_error_names_the_address():
    pytest.importorskip("cosysairsim")
    from srtd_torchrl.envs import get_suite

    port = _free_port()
    with pytest.raises(EnvError, match=f"127.0.0.1:{port}: airsim: no AirSim server answered"):
        get_suite("drone_airsim").make_env("indoor-gt", port=port, timeout=2)


@pytest.mark.skipif(not os.environ.get("SRTD_AIRSIM_ADDRESS"), reason="needs a running AirSim server")
def test_against_a_running_server():
    from srtd_torchrl.envs import get_suite

    env = get_suite("drone_airsim").make_env("indoor-complex", max_episode_steps=3)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (28,)
    for _ in range(3):
        obs, reward, _, truncated, _ = env.step(env.action_space.sample())
    assert truncated and np.isfinite(reward)
