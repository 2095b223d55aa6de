from functools import partial

import pytest
import torch

from srtd_torchrl.methods import TD3BC, FusedTD3BC
from srtd_torchrl.modules import BodyEnsemble, SoftModularBody
from tests.methods.critic_init import assert_independently_he_initialized
from tests.methods.reduced_precision import MODES, train_in
from tests.methods.row_blocks import assert_row_blocks_take_pytorch_s_steps
from tests.methods.test_td3bc import make as make_td3bc
from tests.methods.test_td3bc import make_batch
from tests.objectives.torchrl_pairs import assert_same_td3bc_weights, copy_td3bc_weights


def make(**kw):
    return make_td3bc(FusedTD3BC, **kw)


def test_critic_step_leaves_actor_and_targets_then_the_actor_step_moves_them():
    method = make(policy_delay=2)
    loss = method.loss_module
    data = make_batch()
    snapshot = {name: [p.clone() for p in net.parameters()] for name, net in
                (("actor", loss.actor_network), ("target_q", loss.target_qvalue_network),
                 ("target_actor", loss.target_actor_network))}

    def unchanged(name, net):
        return all(torch.equal(a, b) for a, b in zip(snapshot[name], net.parameters(), strict=True))

    method.update(data)
    assert unchanged("actor", loss.actor_network) and unchanged("target_q", loss.target_qvalue_network)
    method.update(data)
    assert not unchanged("actor", loss.actor_network)
    assert not unchanged("target_q", loss.target_qvalue_network)
    assert not unchanged("target_actor", loss.target_actor_network)


def test_a_reloaded_method_goes_on_with_the_policy_delay_where_it_stopped():
    method, data = make(policy_delay=2), make_batch()
    for _ in range(3):
        method.update(data)
    assert method.updates_done == 3 and int(method.num_updates) == 3
    reloaded = make(policy_delay=2)
    assert "loss_actor" not in reloaded.update(data).keys()  # a fresh method's first update is critic-only
    reloaded.load_state_dict(method.state_dict())
    assert reloaded.updates_done == 3
    assert "loss_actor" in reloaded.update(data).keys()  # the 4th update is an actor step
    assert reloaded.updates_done == 4 and int(reloaded.num_updates) == 4


def test_updates_take_the_torchrl_methods_steps_from_the_same_weights():
    """Eight updates (four actor steps and target updates) of the fused method and of TD3BC on
    TorchRL's TD3BCLoss, from the same weights and smoothing noise, end at the same online and
    target weights: losses, optimizers, policy delay and Polyak update all agree."""
    reference, fused = make_td3bc(TD3BC), make()
    copy_td3bc_weights(fused.loss_module, reference.loss_module)
    data = make_batch()
    for update in range(8):
        for method in (reference, fused):
            torch.manual_seed(update)
            method.update(data)
    assert_same_td3bc_weights(fused.loss_module, reference.loss_module, rtol=1e-4, atol=1e-5)


@pytest.fixture(scope="module")
def fp32_run():
    """(batch, fp32 losses, fp32 actions) after 300 updates: the reference of both reduced precisions."""
    data = make_batch(n=256)
    return data, *train_in("fp32", make, data, updates=300)


@pytest.mark.parametrize("mode", MODES)
def test_reduced_precision_learns_like_fp32(mode, fp32_run):
    """The stated tolerance: after 300 updates on one problem, the critic loss under bf16 autocast
    (``precision="bf16"``) or bfloat16 products (``matmul_precision=medium``) is within 15% of
    fp32's and the actions within 0.05 (mean absolute) of fp32's."""
    data, losses32, act32 = fp32_run
    losses_low, act_low = train_in(mode, make, data, updates=300)
    loss32, loss_low = float(losses32["loss_qvalue"]), float(losses_low["loss_qvalue"])
    assert loss_low != loss32  # the reduced precision reached the products
    assert loss_low == pytest.approx(loss32, rel=0.15)
    assert (act_low - act32).abs().mean() < 0.05


@pytest.mark.slow
def test_compiled_losses_give_the_eager_values():
    data = make_batch()
    eager, compiled = make(), make(compile=True)
    for _ in range(4):
        torch.manual_seed(3)
        e = eager.update(data)
        torch.manual_seed(3)
        c = compiled.update(data)
    torch.testing.assert_close(c["loss_qvalue"], e["loss_qvalue"], rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(c["loss_actor"], e["loss_actor"], rtol=1e-4, atol=1e-5)


def test_networks_in_row_blocks_take_pytorch_s_steps(monkeypatch):
    # 600 rows: blocks on one thread; autograd's gradients through them (the by-hand ones: test_td3bc_row_blocks.py)
    assert_row_blocks_take_pytorch_s_steps(partial(make, hand_gradients=False), make_batch(n=600), monkeypatch)


def test_soft_modular_networks_train_on_the_fused_loss_each_critic_he_initialized():
    torch.manual_seed(0)
    body = partial(SoftModularBody, layers=2, modules=2, hidden=64, representation=8)
    method = FusedTD3BC(observation_dim=3, context_dim=2, action_dim=2, body=body)
    assert isinstance(method.loss_module.qvalue_network, BodyEnsemble)
    assert isinstance(method.actor.module.body, SoftModularBody)
    assert_independently_he_initialized(method, 64)
    data = make_batch()
    losses = [method.update(data) for _ in range(40)]
    assert all(torch.isfinite(v) for v in losses[-1].values())
    assert float(losses[-1]["loss_qvalue"]) < float(losses[0]["loss_qvalue"])
