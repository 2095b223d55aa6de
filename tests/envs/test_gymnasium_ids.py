"""Every task has a Gymnasium id whose env is the one the package collects and evaluates on."""

import gymnasium as gym
import numpy as np
import pytest

from srtd_torchrl.envs import env_id, env_spec, get_suite, register_gymnasium_ids
from srtd_torchrl.errors import EnvError


def test_registered_ids_make_the_suites_env_with_its_settings():
    ids = register_gymnasium_ids(("mt10", "drone"))
    assert len(ids) == 16 and "srtd/mt10-door-open-v3" in ids and env_id("drone", get_suite("drone").tasks[0]) in ids
    env = gym.make("srtd/mt10-push-v3", max_episode_steps=7, reward_transform="scaled")
    ours = get_suite("mt10").make_env("push-v3", max_episode_steps=7, reward_transform="scaled")
    a, _ = env.reset(seed=3)
    b, _ = ours.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    action = np.full(4, 0.3, dtype=np.float32)
    steps = 0
    while True:
        step, mine = env.step(action), ours.step(action)
        np.testing.assert_array_equal(step[0], mine[0])
        assert step[1] == mine[1]
        steps += 1
        if step[2] or step[3]:
            break
    assert steps == 7
    env.close()
    ours.close()
    assert register_gymnasium_ids(("mt10",)) == ids[:10]  # registering again is harmless


def test_a_spec_makes_its_env_without_registration_and_refuses_unknown_tasks():
    spec = env_spec("drone", get_suite("drone").tasks[1], max_episode_steps=5, reward_transform="raw",
                    benchmark_seed=0)
    env = gym.make(spec)
    assert env.unwrapped.task == get_suite("drone").tasks[1] and env.unwrapped.max_episode_steps == 5
    env.close()
    with pytest.raises(EnvError, match="unknown task 'fly-v3'"):
        env_spec("mt10", "fly-v3")
