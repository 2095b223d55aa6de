import math

import pytest
import torch
from tensordict import TensorDict

from srtd_torchrl.modules import (
    TASK_CONTEXT,
    ObservationNormalizer,
    make_deterministic_actor,
    make_mlp,
    make_qvalue,
    make_tanh_gaussian_actor,
)


def batch(n=16, obs=3, ctx=2):
    return TensorDict({"observation": torch.randn(n, obs), TASK_CONTEXT: torch.eye(ctx)[torch.arange(n) % ctx]}, [n])


def test_he_initialization_scales_weights_by_fan_in():
    torch.manual_seed(0)
    mlp = make_mlp(400, 1, hidden=(300,))
    first = mlp[0].weight
    assert first.std().item() == pytest.approx(math.sqrt(2 / 400), rel=0.05)
    assert (mlp[0].bias == 0).all()


def test_actor_reads_observation_and_context_and_squashes():
    actor = make_deterministic_actor(observation_dim=3, context_dim=2, action_dim=4, hidden=(8,))
    out = actor(batch())
    assert out["action"].shape == (16, 4) and out["action"].abs().max() <= 1
    changed = batch()
    changed[TASK_CONTEXT] = 1 - changed[TASK_CONTEXT]
    assert not torch.allclose(actor(changed)["action"], out["action"])  # the context matters


def test_qvalue_and_gaussian_actor_shapes():
    td = batch()
    td["action"] = torch.zeros(16, 4)
    q = make_qvalue(observation_dim=3, context_dim=2, action_dim=4, hidden=(8,))
    assert q(td)["state_action_value"].shape == (16, 1)
    actor = make_tanh_gaussian_actor(observation_dim=3, context_dim=2, action_dim=4, hidden=(8,))
    assert actor(batch())["action"].abs().max() <= 1


def test_normalizer_statistics_travel_in_the_state_dict():
    data = torch.randn(100, 3) * 5 + 2
    norm = ObservationNormalizer.from_data(data)
    actor = make_deterministic_actor(observation_dim=3, context_dim=2, action_dim=1, hidden=(4,), normalizer=norm)
    state = actor.state_dict()
    assert any(k.endswith("normalizer.loc") for k in state)
    assert norm(data, torch.zeros(100, 2)).mean(0).abs().max() < 1e-4
