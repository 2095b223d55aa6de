import copy
from functools import partial

import pytest
import torch

from srtd_torchrl.modules import BodyEnsemble, EnsembleMLP, ObservationNormalizer, SoftModularBody, make_ensemble_qvalue

BODY = partial(SoftModularBody, layers=2, modules=3, hidden=16, representation=8)
OBS, CTX, ACT = 5, 3, 2


def ensemble_and_bodies(members: int = 2, **kwargs):
    """A BodyEnsemble and the bodies it stacked, rebuilt from the same seed."""
    sizes = dict(input_dim=OBS + ACT, context_dim=CTX, output_dim=1)
    torch.manual_seed(0)
    ensemble = BodyEnsemble(body=BODY, members=members, **sizes, **kwargs)
    torch.manual_seed(0)
    return ensemble, [BODY(**sizes) for _ in range(members)]


def inputs(*batch: int):
    g = torch.Generator().manual_seed(1)
    return (torch.randn(*batch, OBS, generator=g), torch.eye(CTX)[torch.randint(CTX, batch, generator=g)],
            torch.rand(*batch, ACT, generator=g) * 2 - 1)


def test_each_member_is_the_body_it_was_built_as_forward_and_backward():
    ensemble, bodies = ensemble_and_bodies(members=3)
    x = inputs(7)
    out = ensemble(*x)
    expected = torch.stack([body(*x) for body in bodies])
    assert out.shape == (3, 7, 1)
    torch.testing.assert_close(out, expected)
    out.square().sum().backward()
    expected.square().sum().backward()
    for name, _ in bodies[0].named_parameters():
        stacked = getattr(ensemble, name.replace(".", "__"))
        for k, body in enumerate(bodies):
            torch.testing.assert_close(stacked.grad[k], body.get_parameter(name).grad)


def test_members_start_different_and_keep_their_bodys_initialization():
    ensemble, bodies = ensemble_and_bodies()
    weights = ensemble.module_weight
    assert not torch.equal(weights[0], weights[1])
    torch.testing.assert_close(weights[1], bodies[1].module_weight)


def test_leading_batch_dims_and_a_prefix_of_members():
    ensemble, _ = ensemble_and_bodies()
    x = inputs(4, 6)
    full = ensemble(*x)
    assert full.shape == (2, 4, 6, 1)
    torch.testing.assert_close(full[:, 1], ensemble(*(t[1] for t in x)))
    torch.testing.assert_close(ensemble(*x, members=1)[0], full[0])


def test_detach_keeps_input_gradients_but_not_parameter_gradients():
    ensemble, _ = ensemble_and_bodies()
    observation, context, action = inputs(4)
    action.requires_grad_(True)
    ensemble(observation, context, action, members=1, detach=True).sum().backward()
    assert action.grad is not None and action.grad.abs().sum() > 0
    assert all(p.grad is None for p in ensemble.parameters())


def test_the_normalizer_is_applied_once_to_the_observation():
    normalizer = ObservationNormalizer(torch.full((OBS,), 2.0), torch.full((OBS,), 4.0))
    ensemble, bodies = ensemble_and_bodies(normalizer=normalizer)
    observation, context, action = inputs(5)
    expected = torch.stack([body((observation - 2.0) / 4.0, context, action) for body in bodies])
    torch.testing.assert_close(ensemble(observation, context, action), expected)


def test_a_deep_copy_is_an_independent_target_network():
    ensemble, _ = ensemble_and_bodies()
    target = copy.deepcopy(ensemble).requires_grad_(False)
    x = inputs(3)
    torch.testing.assert_close(target(*x), ensemble(*x))
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), [torch.zeros_like(p) for p in ensemble.parameters()], 1.0)
    assert all(torch.count_nonzero(p) == 0 for p in target.parameters())
    assert any(torch.count_nonzero(p) > 0 for p in ensemble.parameters())


def test_state_dict_names_the_bodys_parameters_and_round_trips():
    ensemble, bodies = ensemble_and_bodies()
    state = ensemble.state_dict()
    assert {name.replace(".", "__") for name, _ in bodies[0].named_parameters()} <= set(state)
    other, _ = ensemble_and_bodies()
    with torch.no_grad():
        for p in other.parameters():
            p.zero_()
    other.load_state_dict(state)
    x = inputs(3)
    torch.testing.assert_close(other(*x), ensemble(*x))


def test_runs_under_bfloat16_autocast_close_to_float32():
    ensemble, _ = ensemble_and_bodies()
    x = inputs(16)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        low = ensemble(*x).float()
    full = ensemble(*x)
    assert not torch.equal(low, full)  # the members ran in bfloat16
    torch.testing.assert_close(low, full, atol=0.1, rtol=0.05)


def test_bad_member_counts_are_refused():
    with pytest.raises(ValueError, match="members: got 0, expected at least 1"):
        BodyEnsemble(body=BODY, members=0, input_dim=OBS + ACT, context_dim=CTX, output_dim=1)
    ensemble, _ = ensemble_and_bodies()
    with pytest.raises(ValueError, match="members: got 3, expected 1 to 2"):
        ensemble(*inputs(2), members=3)


def test_make_ensemble_qvalue_picks_the_hand_batched_mlp_or_the_vmapped_body():
    sizes = dict(observation_dim=OBS, context_dim=CTX, action_dim=ACT, hidden=(8,))
    assert isinstance(make_ensemble_qvalue(**sizes), EnsembleMLP)
    critics = make_ensemble_qvalue(**sizes, body=BODY)
    assert isinstance(critics, BodyEnsemble) and critics.members == 2
    assert critics(*inputs(4)).shape == (2, 4, 1)
