"""Observation normalization: global and per-task statistics, picked by the one-hot id, inside the networks."""

import pytest
import torch

from srtd_torchrl.modules import ObservationNormalizer, make_deterministic_actor, make_normalizer
from srtd_torchrl.modules.normalization import NORMALIZATIONS


def two_tasks() -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    task_id = torch.arange(400) // 200
    observation = torch.randn(400, 3, generator=g) * torch.tensor([1.0, 10.0])[task_id, None] + 5.0 * task_id[:, None]
    return observation, task_id


def test_per_task_statistics_z_score_each_task_by_its_own_mean_and_std_plus_eps():
    observation, task_id = two_tasks()
    norm = make_normalizer("per_task", observation=observation, task_id=task_id, num_tasks=2)
    out = norm(observation, torch.nn.functional.one_hot(task_id, 2).float())
    for task in (0, 1):
        rows = observation[task_id == task]
        expected = (rows - rows.mean(0)) / (rows.std(0) + 1e-3)
        torch.testing.assert_close(out[task_id == task], expected)


def test_per_task_statistics_read_the_one_hot_that_leads_a_longer_context():
    observation, task_id = two_tasks()
    norm = make_normalizer("per_task", observation=observation, task_id=task_id, num_tasks=2)
    one_hot = torch.nn.functional.one_hot(task_id, 2).float()
    with_z = torch.cat([one_hot, torch.randn(400, 4)], dim=1)  # one_hot_embedding's context
    torch.testing.assert_close(norm(observation, with_z), norm(observation, one_hot))


def test_global_statistics_ignore_the_context_and_none_builds_nothing():
    observation, task_id = two_tasks()
    norm = make_normalizer("global", observation=observation, task_id=task_id, num_tasks=2)
    out = norm(observation, torch.randn(400, 7))
    torch.testing.assert_close(out, (observation - observation.mean(0)) / (observation.std(0) + 1e-3))
    assert make_normalizer("none", observation=observation, task_id=task_id, num_tasks=2) is None
    assert NORMALIZATIONS == ("none", "global", "per_task")


def test_bad_modes_and_shapes_are_refused():
    observation, task_id = two_tasks()
    with pytest.raises(ValueError, match="expected one of"):
        make_normalizer("true", observation=observation, task_id=task_id, num_tasks=2)
    with pytest.raises(ValueError, match="2 or more observations of each of the 3 tasks"):
        make_normalizer("per_task", observation=observation, task_id=task_id, num_tasks=3)
    with pytest.raises(ValueError, match="one shape"):
        ObservationNormalizer(torch.zeros(2, 3), torch.ones(3))


def test_per_task_statistics_travel_in_an_actors_state_dict():
    observation, task_id = two_tasks()
    norm = make_normalizer("per_task", observation=observation, task_id=task_id, num_tasks=2)
    actor = make_deterministic_actor(observation_dim=3, context_dim=2, action_dim=1, hidden=(4,), normalizer=norm)
    state = actor.state_dict()
    loc = next(v for k, v in state.items() if k.endswith("normalizer.loc"))
    assert loc.shape == (2, 3)
