import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from srtd_torchrl.envs import get_suite
from srtd_torchrl.envs.metaworld_env import NUM_CONFIGURATIONS, MetaWorldTaskEnv, configuration_order
from srtd_torchrl.errors import EnvError


@pytest.fixture(scope="module")
def reach():
    return get_suite("mt10").make_env("reach-v3", max_episode_steps=10)


def test_spaces_and_shapes(reach):
    obs, info = reach.reset(seed=0)
    assert obs.shape == (39,) and obs.dtype == np.float32
    assert reach.observation_space.contains(obs)
    assert reach.action_space.shape == (4,)
    assert int(info["task_id"]) == 0
    obs, reward, terminated, truncated, info = reach.step(reach.action_space.sample())
    assert obs.dtype == np.float32 and isinstance(reward, float)
    assert not terminated and not truncated
    assert set(info) >= {"raw_reward", "success", "task_id"}


def test_gymnasium_env_checker_passes():
    check_env(get_suite("mt10").make_env("drawer-close-v3", max_episode_steps=5), skip_render_check=True)


def test_truncates_at_max_episode_steps_never_terminates(reach):
    reach.reset(seed=1)
    flags = [reach.step(np.zeros(4, np.float32))[2:4] for _ in range(10)]
    assert [t for t, _ in flags] == [False] * 10
    assert [tr for _, tr in flags] == [False] * 9 + [True]


def test_configurations_cycle_through_all_50_in_seeded_order(reach):
    reach.reset(seed=3)
    visited = [reach.config_index]
    for _ in range(NUM_CONFIGURATIONS - 1):
        reach.reset()
        visited.append(reach.config_index)
    assert sorted(visited) == list(range(NUM_CONFIGURATIONS))
    assert visited == configuration_order(3).tolist()
    reach.reset()
    assert reach.config_index == visited[0]  # the 51st episode starts the cycle again


def test_episode_index_option_continues_the_cycle(reach):
    reach.reset(seed=5)
    for _ in range(6):
        reach.reset()
    seventh = reach.config_index
    reach.reset(seed=5, options={"episode_index": 6})
    assert reach.config_index == seventh and reach.episode_index == 7


def test_seed_fixes_order_and_goals_differ_between_configurations(reach):
    assert configuration_order(0).tolist() != configuration_order(1).tolist()
    first, _ = reach.reset(seed=0, options={"config_index": 0})
    again, _ = reach.reset(seed=0, options={"config_index": 0})
    other, _ = reach.reset(options={"config_index": 1})
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first[-3:], other[-3:])  # the goal is observed (last 3 entries)


def test_relative_reward_is_difference_of_scaled_raw_rewards():
    env = get_suite("mt10").make_env("push-v3", max_episode_steps=6, reward_transform="relative")
    env.reset(seed=0)
    raw, rel = [], []
    for _ in range(6):
        _, reward, _, _, info = env.step(env.action_space.sample())
        raw.append(float(info["raw_reward"]))
        rel.append(reward)
    scaled = np.array(raw) / 10
    np.testing.assert_allclose(rel, np.diff(scaled, prepend=0.0), rtol=1e-5, atol=1e-6)


def test_success_flag_comes_from_metaworld_with_the_scripted_expert():
    from metaworld.policies import SawyerReachV3Policy

    env = get_suite("mt10").make_env("reach-v3", max_episode_steps=150)
    policy = SawyerReachV3Policy()
    obs, _ = env.reset(seed=0)
    successes = []
    for _ in range(150):
        obs, _, _, _, info = env.step(policy.get_action(obs))
        successes.append(bool(info["success"]))
    assert successes[-1] and not successes[0]


def test_one_hot_and_bad_arguments():
    env = get_suite("mt10").make_env("window-close-v3", max_episode_steps=5)
    assert env.task_one_hot.tolist() == [0.0] * 9 + [1.0]
    with pytest.raises(EnvError, match="task_id"):
        MetaWorldTaskEnv("reach-v3", task_id=10, num_tasks=10)
    with pytest.raises(EnvError, match="max_episode_steps"):
        MetaWorldTaskEnv("reach-v3", task_id=0, num_tasks=10, max_episode_steps=0)
    with pytest.raises(EnvError, match="config_index"):
        env.reset(options={"config_index": 50})
