import torch
from torchrl.envs.utils import check_env_specs

from srtd_torchrl.envs import get_suite, make_suite_env, make_torchrl_env


def test_torchrl_view_passes_spec_check_and_reads_info():
    env = make_torchrl_env("mt10", "reach-v3", max_episode_steps=4)
    check_env_specs(env)
    rollout = env.rollout(4)
    assert rollout["observation"].shape == (4, 39)
    assert rollout["next", "success"].dtype == torch.bool
    assert rollout["next", "truncated"].squeeze(-1).tolist() == [False, False, False, True]
    assert (rollout["next", "task_id"] == 0).all()


def test_whole_suite_steps_together_one_env_per_task():
    suite = get_suite("mt10")
    env = make_suite_env(suite, max_episode_steps=3)
    rollout = env.rollout(3)
    assert rollout.batch_size == (10, 3)
    assert rollout["next", "task_id"][:, 0].tolist() == list(range(10))
    assert rollout["next", "truncated"][:, -1].all()
    env.close()
