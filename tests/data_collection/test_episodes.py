import numpy as np
import pytest

from data_collection.datasets import _Rotation
from data_collection.episodes import record_episode
from srtd_torchrl.envs import get_suite


def test_recorded_episode_matches_the_env_and_rotating_ids():
    env = get_suite("mt10").make_env("reach-v3", max_episode_steps=12)
    policies = {3: lambda o: np.full(4, 0.5, np.float32), 7: lambda o: np.full(4, -0.5, np.float32)}
    rotation = _Rotation(policies, [3, 7], every=5)
    episode = record_episode(env, rotation, behavior_id=rotation.acting, seed=0)
    assert episode["behavior_id"].tolist() == [3] * 5 + [7] * 5 + [3] * 2
    assert (episode["action"][:5] == 0.5).all() and (episode["action"][5:10] == -0.5).all()
    assert (episode["next", "observation"][:-1] == episode["observation"][1:]).all()
    assert episode["next", "truncated"].squeeze(-1).tolist() == [False] * 11 + [True]


def test_scripted_controllers_do_not_warn_of_the_clipping_the_env_does(recwarn):
    import numpy as np

    from data_collection.policies import ScriptedPolicy
    from srtd_torchrl.envs import get_suite

    env = get_suite("mt10").make_env("push-v3", max_episode_steps=30)
    policy = ScriptedPolicy("push-v3", noise=0, seed=0)
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(np.asarray(policy(obs)))
    env.close()
    assert not [w for w in recwarn if "may be too high" in str(w.message)]


def test_correlated_noise_keeps_its_spread_and_persists_and_zero_is_the_iid_noise():
    from data_collection.policies import ScriptedPolicy

    obs = get_suite("mt10").make_env("push-v3", max_episode_steps=5).reset(seed=0)[0]
    iid, same = ScriptedPolicy("push-v3", noise=0.2, seed=1), ScriptedPolicy("push-v3", noise=0.2, seed=1,
                                                                              correlation=0.0)
    assert all(np.array_equal(iid(obs), same(obs)) for _ in range(5))
    expert = ScriptedPolicy("push-v3", noise=0.0, seed=0)(obs)

    def deviations(correlation):
        policy = ScriptedPolicy("push-v3", noise=0.01, seed=2, correlation=correlation)  # small: never clipped
        return np.stack([policy(obs) - expert for _ in range(4000)])

    free = np.flatnonzero(np.abs(expert) < 0.9)  # dimensions the clip at +-1 never reaches
    assert len(free) >= 1
    for correlation in (0.0, 0.9):
        d = deviations(correlation)[:, free]
        lag_one = np.mean([np.corrcoef(d[:-1, i], d[1:, i])[0, 1] for i in range(len(free))])
        assert abs(lag_one - correlation) < 0.06 and abs(d.std() - 0.01) < 0.002
    with pytest.raises(ValueError, match="correlation: got 1.0"):
        ScriptedPolicy("push-v3", noise=0.1, seed=0, correlation=1.0)
