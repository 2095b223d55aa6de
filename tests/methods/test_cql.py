from functools import partial

import pytest
import torch
from torchrl.objectives import CQLLoss

from srtd_torchrl.methods import CQL
from tests.methods.test_td3bc import make_batch


def make(**loss_kwargs):
    torch.manual_seed(0)
    loss = partial(CQLLoss, num_random=3, loss_function="l2", **loss_kwargs)
    return CQL(observation_dim=3, context_dim=2, action_dim=2, hidden=(32, 32), loss=loss)


@pytest.mark.parametrize(
    "kwargs, present, absent",
    [({}, {"loss_alpha", "loss_cql"}, {"loss_alpha_prime"}),
     ({"with_lagrange": True, "lagrange_thresh": 5.0}, {"loss_alpha_prime"}, set()),
     ({"fixed_alpha": True}, {"loss_cql"}, set())],
)
def test_variants_report_their_losses_and_stay_finite(kwargs, present, absent):
    method = make(**kwargs)
    data = make_batch()
    for _ in range(5):
        losses = method.update(data)
    keys = set(losses.keys())
    assert present <= keys and not absent & keys
    assert all(torch.isfinite(v) for v in losses.values())


def test_fixed_alpha_keeps_the_temperature():
    method = make(fixed_alpha=True, alpha_init=0.3)
    for _ in range(3):
        method.update(make_batch())
    assert float(method.loss_module.log_alpha.exp()) == pytest.approx(0.3)


def test_critic_loss_falls_on_a_fixed_batch():
    method = make()
    data = make_batch()
    losses = [float(method.update(data)["loss_qvalue"]) for _ in range(150)]
    assert sum(losses[-10:]) < 0.5 * sum(losses[:10])
