import pytest
import torch
from torchrl.objectives import CQLLoss, TD3BCLoss

from srtd_torchrl.modules import SoftModularBody, make_deterministic_actor, make_qvalue, make_tanh_gaussian_actor
from srtd_torchrl.objectives import reinitialize_critic_copies

SIZES = dict(observation_dim=20, context_dim=4, action_dim=4, hidden=(128, 128))
HE_HIDDEN = (2 / 128) ** 0.5  # std of a He-initialized 128 -> 128 layer


def td3bc_loss(**sizes) -> TD3BCLoss:
    return TD3BCLoss(actor_network=make_deterministic_actor(**sizes), qvalue_network=make_qvalue(**sizes),
                     bounds=(-1.0, 1.0))


def copy_stds(loss, key=("module", "net", "2", "weight")) -> torch.Tensor:
    weight = loss.qvalue_network_params.get(key).detach()
    return weight.flatten(1).std(dim=1)


def test_torchrl_draws_its_copies_wider_than_he_init():
    torch.manual_seed(0)
    assert (copy_stds(td3bc_loss(**SIZES)) > 1.8 * HE_HIDDEN).all()  # uniform between the weights' min and max


def test_copies_become_independent_he_initialized_networks_with_equal_targets():
    torch.manual_seed(0)
    loss = td3bc_loss(**SIZES)
    reinitialize_critic_copies(loss, lambda: make_qvalue(**SIZES))
    stds = copy_stds(loss)
    assert torch.allclose(stds, torch.full_like(stds, HE_HIDDEN), rtol=0.05)
    weight = loss.qvalue_network_params.get(("module", "net", "2", "weight"))
    assert not torch.equal(weight[0], weight[1])
    assert (loss.qvalue_network_params.get(("module", "net", "2", "bias")) == 0).all()
    for key, value in loss.qvalue_network_params.items(True, True):
        torch.testing.assert_close(loss.target_qvalue_network_params.get(key), value.detach())


def test_the_copies_stay_the_optimized_parameters():
    torch.manual_seed(0)
    loss = td3bc_loss(**SIZES)
    before = {id(p) for p in loss.qvalue_network_params.values(True, True)}
    reinitialize_critic_copies(loss, lambda: make_qvalue(**SIZES))
    assert {id(p) for p in loss.qvalue_network_params.values(True, True)} == before


def test_soft_modular_critics_of_cql_get_he_modules():
    torch.manual_seed(0)
    body = lambda **kw: SoftModularBody(**kw, hidden=64, representation=16)  # noqa: E731
    sizes = dict(SIZES, body=body)
    actor = make_tanh_gaussian_actor(**sizes)
    loss = CQLLoss(actor_network=actor, qvalue_network=make_qvalue(**sizes), action_spec=actor.spec)
    reinitialize_critic_copies(loss, lambda: make_qvalue(**sizes))
    stds = copy_stds(loss, ("module", "module_weight"))
    assert torch.allclose(stds, torch.full_like(stds, (2 / 64) ** 0.5), rtol=0.05)


@pytest.mark.parametrize("hidden", [(128,), (64, 64)])
def test_a_critic_of_another_shape_is_refused_naming_the_parameters(hidden):
    loss = td3bc_loss(**SIZES)
    with pytest.raises(ValueError, match="make_critic: its parameters"):
        reinitialize_critic_copies(loss, lambda: make_qvalue(**dict(SIZES, hidden=hidden)))


def test_a_loss_that_keeps_one_critic_is_left_as_it_is():
    torch.manual_seed(0)
    loss = TD3BCLoss(actor_network=make_deterministic_actor(**SIZES), qvalue_network=make_qvalue(**SIZES),
                     bounds=(-1.0, 1.0), num_qvalue_nets=1)
    loss.convert_to_functional(make_qvalue(**SIZES), "single_critic")  # no expand_dim: no copies dimension
    before = loss.single_critic_params.clone()
    reinitialize_critic_copies(loss, lambda: make_qvalue(**SIZES), name="single_critic")
    assert (loss.single_critic_params == before).all()
