from functools import partial

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives import TD3BCLoss

from srtd_torchrl.methods import TD3BC, FusedTD3BC
from tests.methods.critic_init import assert_independently_he_initialized


def make_batch(n=64, obs=3, ctx=2, act=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    return TensorDict({
        "observation": torch.randn(n, obs, generator=g), "task_context": torch.eye(ctx)[torch.arange(n) % ctx],
        "action": torch.rand(n, act, generator=g) * 2 - 1,
        "next": {"observation": torch.randn(n, obs, generator=g), "task_context": torch.eye(ctx)[torch.arange(n) % ctx],
                 "reward": torch.randn(n, 1, generator=g), "done": torch.zeros(n, 1, dtype=torch.bool),
                 "terminated": torch.zeros(n, 1, dtype=torch.bool)},
    }, [n])


def make(cls=TD3BC, **kw):
    torch.manual_seed(0)
    return cls(observation_dim=3, context_dim=2, action_dim=2, hidden=(32, 32), lr=1e-3, **kw)


BOTH = pytest.mark.parametrize("cls", [TD3BC, FusedTD3BC], ids=["torchrl", "fused"])


@BOTH
def test_actor_steps_every_policy_delay_and_the_policy_shares_its_weights(cls):
    method = make(cls, policy_delay=3)
    data = make_batch()
    before = method.policy(data.clone())["action"].clone()
    keys = [sorted(method.update(data).keys()) for _ in range(6)]
    assert keys.count(["loss_actor", "loss_qvalue"]) == 2 and int(method.num_updates) == 6
    assert not torch.allclose(method.policy(data.clone())["action"], before)


@BOTH
def test_critic_loss_falls_on_a_fixed_batch(cls):
    method = make(cls)
    data = make_batch()
    losses = [float(method.update(data)["loss_qvalue"]) for _ in range(300)]
    assert all(map(torch.isfinite, map(torch.tensor, losses)))
    assert sum(losses[-20:]) / 20 < 0.5 * sum(losses[:20]) / 20


def test_critic_step_does_not_move_the_actor_and_targets_lag():
    method = make(policy_delay=2)
    data = make_batch()
    actor_before = [p.clone() for p in method.loss_module.actor_network_params.values(True, True)]
    target_before = [p.clone() for p in method.loss_module.target_qvalue_network_params.values(True, True)]
    method.update(data)  # update 1: critic only
    assert all(torch.equal(a, b) for a, b in zip(actor_before, method.loss_module.actor_network_params.values(True, True), strict=True))
    assert all(torch.equal(a, b) for a, b in zip(target_before, method.loss_module.target_qvalue_network_params.values(True, True), strict=True))
    method.update(data)  # update 2: actor and targets
    assert not all(torch.equal(a, b) for a, b in zip(actor_before, method.loss_module.actor_network_params.values(True, True), strict=True))


@BOTH
def test_same_seed_same_first_losses(cls):
    first = [make(cls).update(make_batch())["loss_qvalue"] for _ in range(2)]
    assert torch.equal(first[0], first[1])


def test_a_custom_loss_plugs_in():
    class WeightedBC(TD3BCLoss):
        pass

    method = make(loss=partial(WeightedBC, bounds=(-1.0, 1.0), alpha=1.0, loss_function="l2"))
    assert isinstance(method.loss_module, WeightedBC)
    assert method.update(make_batch())["loss_qvalue"].isfinite()


@BOTH
def test_state_dict_round_trip_continues_identically(cls):
    a, b = make(cls), make(cls)
    data = make_batch()
    for _ in range(4):
        a.update(data)
    b.load_state_dict(a.state_dict())
    b.load_optimizer_state(a.optimizer_state())
    torch.manual_seed(5)
    next_a = a.update(data)["loss_qvalue"]
    torch.manual_seed(5)
    next_b = b.update(data)["loss_qvalue"]
    torch.testing.assert_close(next_a, next_b, rtol=0, atol=0)
    torch.testing.assert_close(a.policy(data.clone())["action"], b.policy(data.clone())["action"])


@BOTH
def test_each_critic_starts_he_initialized_on_its_own(cls):
    torch.manual_seed(0)
    assert_independently_he_initialized(cls(observation_dim=3, context_dim=2, action_dim=2, hidden=(128, 128)), 128)
