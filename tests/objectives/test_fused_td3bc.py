import copy
from functools import partial

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives import TD3BCLoss

from srtd_torchrl.modules import (
    EnsembleMLP,
    SoftModularBody,
    make_deterministic_actor,
    make_ensemble_qvalue,
    make_qvalue,
)
from srtd_torchrl.objectives import FusedTD3BCLoss, PerSampleTD3BCLoss
from tests.objectives.torchrl_pairs import assert_critic_grads_equal, copy_params, copy_td3bc_weights

OBS, CTX, ACT, HIDDEN = 5, 3, 2, (32, 32)


def batch(n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    ctx = torch.eye(CTX)[torch.arange(n) % CTX]
    return TensorDict({
        "observation": torch.randn(n, OBS, generator=g), "task_context": ctx,
        "action": torch.rand(n, ACT, generator=g) * 2 - 1,
        "next": {"observation": torch.randn(n, OBS, generator=g), "task_context": ctx,
                 "reward": torch.randn(n, 1, generator=g), "done": torch.arange(n)[:, None] % 7 == 0,
                 "terminated": torch.arange(n)[:, None] % 7 == 0},
    }, [n])


def fused_from_torchrl(reference: TD3BCLoss, actor, reduction: str = "mean") -> FusedTD3BCLoss:
    """A FusedTD3BCLoss holding exactly the reference's online and target weights."""
    critics = EnsembleMLP(members=2, in_features=OBS + CTX + ACT, out_features=1, hidden=HIDDEN)
    fused = FusedTD3BCLoss(actor_network=copy.deepcopy(actor), qvalue_network=critics, gamma=0.99,
                           reduction=reduction)
    copy_td3bc_weights(fused, reference)
    return fused


def make_pair(loss=TD3BCLoss, reduction="mean"):
    torch.manual_seed(0)
    actor = make_deterministic_actor(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN)
    qvalue = make_qvalue(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=HIDDEN)
    reference = loss(actor_network=actor, qvalue_network=qvalue, bounds=(-1.0, 1.0), alpha=2.5,
                     policy_noise=0.2, noise_clip=0.5, loss_function="l2", reduction=reduction)
    reference.make_value_estimator(gamma=0.99)
    with torch.no_grad():  # targets apart from the online weights, so a mix-up would show
        for p in reference.target_qvalue_network_params.values(True, True):
            p.mul_(0.9)
        for p in reference.target_actor_network_params.values(True, True):
            p.mul_(1.1)
    return reference, fused_from_torchrl(reference, actor, reduction)


@pytest.fixture
def pair():
    return make_pair()


def test_critic_loss_and_gradients_equal_torchrl_td3bcloss(pair):
    reference, fused = pair
    data = batch()
    torch.manual_seed(1)  # the same target-smoothing noise for both
    ref_loss, _ = reference.qvalue_loss(data.clone())
    torch.manual_seed(1)
    loss, meta = fused.qvalue_loss(data)
    torch.testing.assert_close(loss, ref_loss)
    assert meta["pred_value"].shape == (2, 64)
    assert_critic_grads_equal(loss, ref_loss, fused.qvalue_network, reference)


def test_actor_loss_and_gradients_equal_torchrl_td3bcloss(pair):
    reference, fused = pair
    data = batch()
    ref_loss, ref_meta = reference.actor_loss(data.clone())
    loss, meta = fused.actor_loss(data)
    torch.testing.assert_close(loss, ref_loss)
    torch.testing.assert_close(meta["lmbd"], ref_meta["lmbd"])
    ref_grads = torch.autograd.grad(ref_loss, list(reference.actor_network_params.values(True, True)))
    grads = torch.autograd.grad(loss, list(fused.actor_network.parameters()))
    for g, ref in zip(grads, ref_grads, strict=True):
        torch.testing.assert_close(g, ref)
    assert all(w.grad is None for w in fused.qvalue_network.parameters())


def test_per_sample_losses_equal_per_sample_td3bcloss():
    """reduction='none': each sample's critic loss, and its actor loss with its own BC term."""
    reference, fused = make_pair(PerSampleTD3BCLoss, "none")
    data = batch()
    torch.manual_seed(1)
    ref_loss, _ = reference.qvalue_loss(data.clone())
    torch.manual_seed(1)
    loss, _ = fused.qvalue_loss(data)
    assert loss.shape == (64,) and loss.std() > 0
    torch.testing.assert_close(loss, ref_loss)
    ref_actor, ref_meta = reference.actor_loss(data.clone())
    actor, meta = fused.actor_loss(data)
    assert actor.shape == (64,)
    torch.testing.assert_close(actor, ref_actor)
    torch.testing.assert_close(meta["lmbd"], ref_meta["lmbd"])
    q, bc = fused.actor_terms(data)
    torch.testing.assert_close(-meta["lmbd"] * q + bc, actor)
    torch.testing.assert_close(bc.mean(), meta["bc_loss"])
    with pytest.raises(ValueError, match="reduction: got 'sum'"):
        FusedTD3BCLoss(fused.actor_network, fused.qvalue_network, reduction="sum")  # positional, as TorchRL's


def torchrl_key(name: str) -> str:
    """A BodyEnsemble parameter's key in a TorchRL loss's flattened stacked critic parameters."""
    return "module." + name.replace("__", ".")  # TorchRL stacks the body under "module"


@pytest.fixture
def softmod_pair():
    """TorchRL's TD3BCLoss and the fused loss, both with Soft-Mod networks holding the same weights."""
    body = partial(SoftModularBody, layers=2, modules=2, hidden=16, representation=8)
    sizes = dict(observation_dim=OBS, context_dim=CTX, action_dim=ACT, body=body)
    torch.manual_seed(0)
    actor = make_deterministic_actor(**sizes)
    reference = TD3BCLoss(actor_network=actor, qvalue_network=make_qvalue(**sizes), bounds=(-1.0, 1.0), alpha=2.5,
                          policy_noise=0.2, noise_clip=0.5, loss_function="l2")
    reference.make_value_estimator(gamma=0.99)
    critics = make_ensemble_qvalue(**sizes)
    fused = FusedTD3BCLoss(actor_network=copy.deepcopy(actor), qvalue_network=critics, gamma=0.99)
    with torch.no_grad():
        for p in reference.target_qvalue_network_params.values(True, True):
            p.mul_(0.9)  # targets apart from the online weights, so a mix-up would show
        for net, params in ((fused.qvalue_network, reference.qvalue_network_params),
                            (fused.target_qvalue_network, reference.target_qvalue_network_params)):
            flat = params.flatten_keys(".")
            for name, p in net.named_parameters():
                p.copy_(flat[torchrl_key(name)])
    copy_params(fused.target_actor_network, reference.target_actor_network_params)
    return reference, fused


def test_a_soft_modular_body_ensemble_gives_torchrl_td3bcloss_values_and_gradients(softmod_pair):
    reference, fused = softmod_pair
    data = batch()
    torch.manual_seed(1)
    ref_loss, _ = reference.qvalue_loss(data.clone())
    torch.manual_seed(1)
    loss, _ = fused.qvalue_loss(data)
    torch.testing.assert_close(loss, ref_loss)
    ref_params = reference.qvalue_network_params.flatten_keys(".")
    ref_grads = dict(zip(ref_params.keys(), torch.autograd.grad(ref_loss, list(ref_params.values())), strict=True))
    names, params = zip(*fused.qvalue_network.named_parameters(), strict=True)
    for name, grad in zip(names, torch.autograd.grad(loss, params), strict=True):
        torch.testing.assert_close(grad, ref_grads[torchrl_key(name)])
    ref_actor, _ = reference.actor_loss(data.clone())
    actor, _ = fused.actor_loss(data)
    torch.testing.assert_close(actor, ref_actor)
