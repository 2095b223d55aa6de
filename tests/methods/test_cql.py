from functools import partial

import pytest
import torch
from torchrl.objectives import CQLLoss

from srtd_torchrl.methods import CQL, FusedCQL
from srtd_torchrl.modules import BodyEnsemble, SoftModularBody
from srtd_torchrl.objectives import FusedCQLLoss
from tests.methods.critic_init import assert_independently_he_initialized
from tests.methods.reduced_precision import MODES, train_in
from tests.methods.row_blocks import assert_row_blocks_take_pytorch_s_steps
from tests.methods.test_td3bc import make_batch

LOSSES = {CQL: partial(CQLLoss, loss_function="l2"), FusedCQL: FusedCQLLoss}
BOTH = pytest.mark.parametrize("cls", [CQL, FusedCQL], ids=["torchrl", "fused"])


def make(cls=FusedCQL, precision=None, critic_lr=1e-4, **loss_kwargs):
    torch.manual_seed(0)
    extra = {} if precision is None else {"precision": precision}
    return cls(observation_dim=3, context_dim=2, action_dim=2, hidden=(32, 32), critic_lr=critic_lr,
               loss=partial(LOSSES[cls], num_random=3, **loss_kwargs), **extra)


@BOTH
@pytest.mark.parametrize(
    "kwargs, present, absent",
    [({}, {"loss_alpha", "loss_cql"}, {"loss_alpha_prime"}),
     ({"with_lagrange": True, "lagrange_thresh": 5.0}, {"loss_alpha_prime"}, set()),
     ({"fixed_alpha": True}, {"loss_cql"}, set())],
)
def test_variants_report_their_losses_and_stay_finite(cls, kwargs, present, absent):
    method = make(cls, **kwargs)
    data = make_batch()
    for _ in range(5):
        losses = method.update(data)
    keys = set(losses.keys())
    assert present <= keys and not absent & keys
    assert all(torch.isfinite(v) for v in losses.values())


@BOTH
def test_fixed_alpha_keeps_the_temperature(cls):
    method = make(cls, fixed_alpha=True, alpha_init=0.3)
    for _ in range(3):
        method.update(make_batch())
    assert float(method.loss_module.log_alpha.exp()) == pytest.approx(0.3)


@BOTH
def test_critic_loss_falls_on_a_fixed_batch(cls):
    method = make(cls, critic_lr=3e-4)  # three times Table 1's rate, so that 300 updates show the fall
    data = make_batch()
    losses = [float(method.update(data)["loss_qvalue"]) for _ in range(300)]
    assert sum(losses[-10:]) < 0.5 * sum(losses[:10])


def test_one_step_moves_actor_critics_temperature_and_targets():
    method = make()
    loss = method.loss_module
    nets = {"actor": loss.actor_network, "critic": loss.qvalue_network, "target": loss.target_qvalue_network}
    before = {name: [p.clone() for p in net.parameters()] for name, net in nets.items()}
    log_alpha = loss.log_alpha.detach().clone()
    method.update(make_batch())
    for name, net in nets.items():
        assert not all(torch.equal(a, b) for a, b in zip(before[name], net.parameters(), strict=True)), name
    assert not torch.equal(log_alpha, loss.log_alpha.detach())


@pytest.fixture(scope="module")
def fp32_run():
    """(batch, fp32 losses, fp32 actions) after 100 updates: the reference of both reduced precisions."""
    data = make_batch(n=128)
    return data, *train_in("fp32", make, data, updates=100)


@pytest.mark.parametrize("mode", MODES)
def test_reduced_precision_learns_like_fp32(mode, fp32_run):
    """The stated tolerance: after 100 updates on one problem, the TD and conservative losses under
    bf16 autocast (``precision="bf16"``) or bfloat16 products (``matmul_precision=medium``) are
    within 15% of fp32's and the mean actions within 0.05 (mean absolute) of fp32's."""
    data, losses32, act32 = fp32_run
    losses_low, act_low = train_in(mode, make, data, updates=100)
    assert float(losses_low["loss_qvalue"]) != float(losses32["loss_qvalue"])  # it reached the products
    for key in ("loss_qvalue", "loss_cql"):
        assert float(losses_low[key]) == pytest.approx(float(losses32[key]), rel=0.15), key
    assert (act_low - act32).abs().mean() < 0.05


@BOTH
def test_each_critic_starts_he_initialized_on_its_own(cls):
    torch.manual_seed(0)
    method = cls(observation_dim=3, context_dim=2, action_dim=2, hidden=(128, 128), loss=LOSSES[cls])
    assert_independently_he_initialized(method, 128)


def test_networks_in_row_blocks_take_pytorch_s_steps(monkeypatch):
    def build(row_blocks):
        torch.manual_seed(0)
        return FusedCQL(observation_dim=3, context_dim=2, action_dim=2, hidden=(32, 32),
                        loss=partial(FusedCQLLoss, num_random=3), row_blocks=row_blocks)

    assert_row_blocks_take_pytorch_s_steps(build, make_batch(n=600), monkeypatch)  # 600 rows: blocks on one thread


def test_soft_modular_critics_train_on_the_fused_loss_each_he_initialized():
    torch.manual_seed(0)
    body = partial(SoftModularBody, layers=2, modules=2, hidden=64, representation=8)
    method = FusedCQL(observation_dim=3, context_dim=2, action_dim=2, body=body,
                      loss=partial(FusedCQLLoss, num_random=3))
    assert isinstance(method.loss_module.qvalue_network, BodyEnsemble)
    assert_independently_he_initialized(method, 64)
    data = make_batch()
    losses = [method.update(data) for _ in range(40)]
    assert all(torch.isfinite(v) for v in losses[-1].values())
    assert float(losses[-1]["loss_qvalue"]) < float(losses[0]["loss_qvalue"])
