import metaworld
import mujoco
import numpy as np
import pytest

from srtd_torchrl.envs.metaworld_configurations import task_configurations
from srtd_torchrl.envs.metaworld_models import new_metaworld_env


def _rollout(env, configuration, steps=30):
    env.set_task(configuration)
    env.max_path_length = 500
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    rollout = [obs]
    for _ in range(steps):
        obs, reward, _, _, info = env.step(rng.uniform(-1, 1, 4))
        rollout += [obs, reward, info["success"]]
    return rollout


@pytest.mark.parametrize("task", ["pick-place-v3", "door-open-v3"])
def test_an_env_on_a_copied_model_steps_exactly_as_metaworlds_own(task):
    configuration = task_configurations(task, 0)[7]
    own = metaworld.env_dict.ALL_V3_ENVIRONMENTS[task]()
    made = new_metaworld_env(task)
    assert type(made) is type(own) and made.task_name == own.task_name
    for name in ("body_pos", "geom_size", "site_pos", "actuator_ctrlrange"):
        np.testing.assert_array_equal(getattr(made.model, name), getattr(own.model, name))
    assert made.model.vis.global_.offwidth == own.model.vis.global_.offwidth
    for ours, theirs in zip(_rollout(made, configuration), _rollout(own, configuration), strict=True):
        np.testing.assert_array_equal(ours, theirs)


def test_each_env_has_a_model_of_its_own_and_the_file_is_compiled_once(monkeypatch):
    new_metaworld_env("window-close-v3")  # compiled here, if no earlier test did
    compiles = []
    compile_file = mujoco.MjModel.from_xml_path
    monkeypatch.setattr(mujoco.MjModel, "from_xml_path", lambda path: compiles.append(path) or compile_file(path))
    first, second = new_metaworld_env("window-close-v3"), new_metaworld_env("window-close-v3")
    assert compiles == []
    pristine = second.model.body_pos.copy()
    first.model.body_pos[:] += 1.0
    np.testing.assert_array_equal(second.model.body_pos, pristine)
    np.testing.assert_array_equal(new_metaworld_env("window-close-v3").model.body_pos, pristine)
    assert "_initialize_simulation" not in vars(first)
