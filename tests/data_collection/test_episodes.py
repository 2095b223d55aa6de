import numpy as np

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
