"""Environment suites: Meta-World MT10/MT50 (and, later, the drone suite) behind one registry."""

from srtd_torchrl.envs.gymnasium_ids import env_id, env_spec, register_gymnasium_ids
from srtd_torchrl.envs.rewards import REWARD_TRANSFORMS, make_reward_transform
from srtd_torchrl.envs.suites import MT10_TASKS, Suite, available_suites, get_suite, register_suite
from srtd_torchrl.envs.torchrl_env import make_suite_env, make_torchrl_env

__all__ = [
    "MT10_TASKS",
    "REWARD_TRANSFORMS",
    "Suite",
    "available_suites",
    "env_id",
    "env_spec",
    "get_suite",
    "make_reward_transform",
    "make_suite_env",
    "make_torchrl_env",
    "register_gymnasium_ids",
    "register_suite",
]
