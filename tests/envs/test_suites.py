import pytest
import torch

from srtd_torchrl.envs import MT10_TASKS, Suite, available_suites, get_suite, register_suite
from srtd_torchrl.errors import EnvError


def test_mt10_is_the_ten_v3_tasks_in_order():
    suite = get_suite("mt10")
    assert suite.tasks == MT10_TASKS and suite.num_tasks == 10
    assert all(t.endswith("-v3") for t in suite.tasks)
    assert suite.task_id("window-close-v3") == 9


def test_mt50_contains_mt10():
    suite = get_suite("mt50")
    assert suite.num_tasks == 50 and set(MT10_TASKS) <= set(suite.tasks)


def test_unknown_suite_and_task_name_the_choices():
    with pytest.raises(EnvError, match="mt10"):
        get_suite("mt11")
    with pytest.raises(EnvError, match="reach-v3"):
        get_suite("mt10").task_id("reach-v2")


def test_one_hot():
    one_hot = get_suite("mt10").one_hot(torch.tensor([0, 3]))
    assert one_hot.shape == (2, 10) and one_hot.dtype == torch.float32
    assert one_hot.argmax(-1).tolist() == [0, 3]


def test_a_new_suite_joins_the_registry(monkeypatch):
    from srtd_torchrl.envs import suites

    monkeypatch.setattr(suites, "_BUILDERS", dict(suites._BUILDERS))
    register_suite("toy", lambda: Suite("toy", ("a", "b"), lambda task, **kw: None, 3, 1))
    assert "toy" in available_suites() and get_suite("toy").task_id("b") == 1
    get_suite.cache_clear()
