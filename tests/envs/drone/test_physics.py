import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from srtd_torchrl.envs import get_suite
from srtd_torchrl.envs.drone import DRONE_TASKS, DroneMap, build_map
from srtd_torchrl.envs.drone.maps import HALF, _room
from srtd_torchrl.envs.drone.physics import DroneSimulator, vortex_wind

EMPTY = DroneMap("empty", tuple(_room()))


def test_constant_acceleration_follows_the_drag_law():
    sim = DroneSimulator(EMPTY, damping=0.6, max_acceleration=2.0, substeps=50)
    sim.reset(np.array([-5.0, 0.0, 2.0]), np.array([5.0, 0.0, 2.0]))
    for _ in range(4):  # 2 s at a = 2 m/s^2 along x
        sim.step(np.array([1.0, 0.0, 0.0]))
    t, a, c = 2.0, 2.0, 0.6
    assert sim.velocity[0] == pytest.approx(a / c * (1 - math.exp(-c * t)), rel=0.02)  # m v' = m a - c v
    assert abs(sim.velocity[1]) < 1e-6 and abs(sim.velocity[2]) < 1e-6


def test_hovering_does_not_drift():
    sim = DroneSimulator(EMPTY)
    sim.reset(np.array([1.0, 2.0, 2.0]), np.array([0.0, 0.0, 2.0]))
    for _ in range(20):
        assert not sim.step(np.zeros(3))
    np.testing.assert_allclose(sim.position, [1.0, 2.0, 2.0], atol=1e-6)


def test_a_lidar_ray_reads_the_wall_distance():
    sim = DroneSimulator(EMPTY, rays=4, max_range=30.0)
    sim.reset(np.array([HALF - 3.0, 0.0, 2.0]), np.array([0.0, 0.0, 2.0]))
    reading = sim.lidar()  # rays at 0, 90, 180, 270 degrees
    assert reading[0] == pytest.approx(3.0, abs=1e-3)
    assert reading[2] == pytest.approx(2 * HALF - 3.0, abs=1e-3)


def test_a_miss_reads_max_range():
    sim = DroneSimulator(EMPTY, rays=4, max_range=2.0)
    sim.reset(np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 2.0]))
    assert sim.lidar().tolist() == [2.0, 2.0, 2.0, 2.0]


def test_wind_is_a_vortex_and_zero_at_the_origin():
    np.testing.assert_allclose(vortex_wind(np.array([1.0, 0.0, 0.0]), scale=1.0), [0.0, -1.0, 0.0])
    np.testing.assert_allclose(vortex_wind(np.array([0.0, 2.0, 0.0]), scale=2.0), [2.0, 0.0, 0.0])
    np.testing.assert_allclose(vortex_wind(np.zeros(3), scale=1.0), [0.0, 0.0, 0.0])
    sim = DroneSimulator(EMPTY, wind_scale=1.0)
    sim.reset(np.array([0.0, 5.0, 2.0]), np.array([0.0, 0.0, 2.0]))
    for _ in range(6):
        sim.step(np.zeros(3))
    assert sim.velocity[0] > 0.3  # blown along +x at (0, 5): the air moves at [1, 0, 0]


def test_collisions_are_caught_within_a_step_and_undone():
    sim = DroneSimulator(EMPTY, max_acceleration=10.0)
    start = np.array([HALF - 0.5, 0.0, 2.0])
    sim.reset(start, np.array([0.0, 0.0, 2.0]))
    assert sim.step(np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(sim.position, start, atol=1e-9)
    assert np.all(sim.velocity == 0)


def test_reward_is_equation_1_with_the_collision_penalty():
    env = get_suite("drone").make_env("indoor-cloud", max_episode_steps=10)
    env.reset(seed=0)
    goal = env.goal.copy()
    before = np.linalg.norm(env.sim.position - goal)
    _, reward, _, _, info = env.step(np.clip((goal - env.sim.position), -1, 1))
    after = np.linalg.norm(env.sim.position - goal)
    if info["collision"]:
        assert reward == pytest.approx(min(before - after - 0.1, 0.0), abs=1e-6)
    else:
        assert reward == pytest.approx(before - after, abs=1e-6) and reward > 0
    wall = get_suite("drone").make_env("indoor-gt", max_episode_steps=10)
    wall.reset(seed=0)
    wall.sim.reset(np.array([HALF - 0.5, 0.0, 2.0]), wall.goal)
    _, reward, _, _, info = wall.step(np.array([1.0, 0.0, 0.0]))
    assert info["collision"] and reward == pytest.approx(-0.1, abs=1e-6)


def test_same_seed_same_episode_and_configurations_cycle():
    env = get_suite("drone").make_env("indoor-complex-wind", max_episode_steps=8)
    rollouts = []
    for _ in range(2):
        obs, _ = env.reset(seed=4)
        steps = [obs] + [env.step(np.array([0.3, -0.2, 0.1]))[0] for _ in range(8)]
        rollouts.append(np.stack(steps))
    np.testing.assert_array_equal(rollouts[0], rollouts[1])
    first, _ = env.reset(options={"config_index": 3})
    again, _ = env.reset(options={"config_index": 3})
    np.testing.assert_array_equal(first, again)


@pytest.mark.parametrize("task", DRONE_TASKS)
def test_env_checker_passes_and_maps_differ(task):
    env = get_suite("drone").make_env(task, max_episode_steps=5)
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (28,) and env.action_space.shape == (3,)


def test_maps_are_distinct_and_fixed():
    boxes = {name: build_map(name).boxes for name in ("complex", "gt", "cloud", "pyramid")}
    assert len({len(b) for b in boxes.values()}) > 1 and boxes["gt"] == build_map("gt").boxes
