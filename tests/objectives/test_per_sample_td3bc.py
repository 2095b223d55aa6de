import pytest
import torch
from torchrl.objectives import TD3BCLoss

from srtd_torchrl.modules import make_deterministic_actor, make_qvalue
from srtd_torchrl.objectives import PerSampleTD3BCLoss
from tests.methods.test_td3bc import make_batch

SIZES = dict(observation_dim=3, context_dim=2, action_dim=2, hidden=(16,))
KWARGS = dict(bounds=(-1.0, 1.0), alpha=2.5, policy_noise=0.2, noise_clip=0.5, loss_function="l2")


def losses(reduction):
    """TorchRL's TD3BCLoss and the per-sample one, with the same actor and the same critic copies."""
    torch.manual_seed(0)
    actor, qvalue = make_deterministic_actor(**SIZES), make_qvalue(**SIZES)
    torch.manual_seed(1)
    reference = TD3BCLoss(actor_network=actor, qvalue_network=qvalue, reduction=reduction, **KWARGS)
    torch.manual_seed(1)
    per_sample = PerSampleTD3BCLoss(actor_network=actor, qvalue_network=qvalue, reduction=reduction, **KWARGS)
    return reference, per_sample


def test_the_batch_mean_is_torchrls_actor_loss_with_its_gradients():
    reference, per_sample = losses("mean")
    data = make_batch()
    ref_loss, ref_meta = reference.actor_loss(data.clone())
    loss, meta = per_sample.actor_loss(data)
    torch.testing.assert_close(loss, ref_loss)
    for key in ("bc_loss", "lmbd"):
        torch.testing.assert_close(meta[key], ref_meta[key])
    params = list(reference.actor_network_params.values(True, True))
    for g, ref in zip(torch.autograd.grad(loss, params), torch.autograd.grad(ref_loss, params), strict=True):
        torch.testing.assert_close(g, ref)


def test_each_sample_carries_its_own_bc_term_where_torchrl_repeats_the_batchs():
    reference, per_sample = losses("none")
    data = make_batch()
    ref_loss, ref_meta = reference.actor_loss(data.clone())
    loss, meta = per_sample.actor_loss(data)
    ref_bc = ref_loss + ref_meta["lmbd"] * ref_meta["state_action_value_actor"]
    assert torch.allclose(ref_bc, ref_bc[0].expand_as(ref_bc))  # TorchRL: one value for the whole batch
    with torch.no_grad():
        action = reference.actor_network(data.clone())["action"]
    expected_bc = (action - data["action"]).pow(2).mean(-1)
    assert expected_bc.std() > 0
    torch.testing.assert_close(loss + meta["lmbd"] * meta["state_action_value_actor"], expected_bc)
    assert loss.mean().item() == pytest.approx(ref_loss.mean().item(), rel=1e-5)
