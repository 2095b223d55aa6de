import metaworld
import mujoco
import numpy as np
import pytest

from srtd_torchrl.envs import get_suite
from srtd_torchrl.envs.metaworld_configurations import task_configurations
from srtd_torchrl.envs.metaworld_models import MAX_COMPILED_MODELS, new_metaworld_env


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
    compiles = _compiles(monkeypatch)
    first, second = new_metaworld_env("window-close-v3"), new_metaworld_env("window-close-v3")
    assert compiles == []
    pristine = second.model.body_pos.copy()
    first.model.body_pos[:] += 1.0
    np.testing.assert_array_equal(second.model.body_pos, pristine)
    np.testing.assert_array_equal(new_metaworld_env("window-close-v3").model.body_pos, pristine)
    assert "_initialize_simulation" not in vars(first)


def _compiles(monkeypatch):
    compiles = []
    compile_file = mujoco.MjModel.from_xml_path
    monkeypatch.setattr(mujoco.MjModel, "from_xml_path", lambda path: compiles.append(path) or compile_file(path))
    return compiles


def test_the_last_ten_compiled_models_are_kept(monkeypatch):
    last_built = {}  # file -> a task on it, least recently built first (MT50's 50 tasks share 36 files)
    for task in get_suite("mt50").tasks:
        env = new_metaworld_env(task)
        last_built.pop(env.fullpath, None)
        last_built[env.fullpath] = task
        env.close()
        if len(last_built) == MAX_COMPILED_MODELS + 1:
            break
    oldest, *kept = last_built.values()
    compiles = _compiles(monkeypatch)
    for task in reversed(kept):
        new_metaworld_env(task)
    assert compiles == []
    new_metaworld_env(oldest)
    assert len(compiles) == 1 and MAX_COMPILED_MODELS == 10
