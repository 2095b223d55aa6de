import pytest
import torch
from torch import nn

from srtd_torchrl.modules import EnsembleMLP
from srtd_torchrl.modules.ensemble import ensemble_linear, first_members


def separate_mlps(ensemble: EnsembleMLP) -> list[nn.Sequential]:
    """Each member as an nn.Sequential of Linear/ReLU holding a copy of its weights."""
    nets = []
    for k in range(ensemble.members):
        layers = []
        for w, b in zip(ensemble.weights, ensemble.biases, strict=True):
            linear = nn.Linear(w.shape[1], w.shape[2])
            with torch.no_grad():
                linear.weight.copy_(w[k].T)
                linear.bias.copy_(b[k, 0])
            layers += [linear, nn.ReLU()]
        nets.append(nn.Sequential(*layers[:-1]))
    return nets


@pytest.mark.parametrize("out_features", [2, 1])  # 1: the output layer as an elementwise product and sum
def test_each_member_is_an_independent_mlp_forward_and_backward(out_features):
    torch.manual_seed(0)
    ensemble = EnsembleMLP(members=3, in_features=5, out_features=out_features, hidden=(16, 8))
    nets = separate_mlps(ensemble)
    a, b = torch.randn(7, 3), torch.randn(7, 2)
    out = ensemble(a, b)
    assert out.shape == (3, 7, out_features)
    expected = torch.stack([net(torch.cat([a, b], -1)) for net in nets])
    torch.testing.assert_close(out, expected)
    out.square().sum().backward()
    expected.square().sum().backward()
    for layer, (w, bias) in enumerate(zip(ensemble.weights, ensemble.biases, strict=True)):
        for k, net in enumerate(nets):
            torch.testing.assert_close(w.grad[k], net[2 * layer].weight.grad.T)
            torch.testing.assert_close(bias.grad[k, 0], net[2 * layer].bias.grad)


def test_leading_batch_dims_and_a_prefix_of_members():
    torch.manual_seed(0)
    ensemble = EnsembleMLP(members=2, in_features=4, out_features=1, hidden=(8,))
    x = torch.randn(5, 6, 4)
    full = ensemble(x)
    assert full.shape == (2, 5, 6, 1)
    torch.testing.assert_close(ensemble(x, members=1)[0], full[0])


def test_detach_keeps_input_gradients_but_not_weight_gradients():
    ensemble = EnsembleMLP(members=2, in_features=3, out_features=1, hidden=(8,))
    x = torch.randn(4, 3, requires_grad=True)
    ensemble(x, members=1, detach=True).sum().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
    assert all(p.grad is None for p in ensemble.parameters())


def test_members_start_different_with_he_scale():
    torch.manual_seed(0)
    ensemble = EnsembleMLP(members=2, in_features=256, out_features=1, hidden=(256,))
    w = ensemble.weights[0]
    assert not torch.equal(w[0], w[1])
    assert w[0].std().item() == pytest.approx((2 / 256) ** 0.5, rel=0.05)
    assert all(torch.count_nonzero(b) == 0 for b in ensemble.biases)


def graph_node_names(out: torch.Tensor) -> set[str]:
    """Names of every autograd node between ``out`` and the leaves."""
    names, stack, seen = set(), [out.grad_fn], set()
    while stack:
        node = stack.pop()
        if node is None or node in seen:
            continue
        seen.add(node)
        names.add(type(node).__name__)
        stack.extend(fn for fn, _ in node.next_functions)
    return names


def test_a_call_on_all_members_backpropagates_into_the_parameters_without_slicing_them():
    stacked = torch.randn(2, 3, 4)
    assert first_members(stacked, 2) is stacked
    assert first_members(stacked, 1).shape == (1, 3, 4) and first_members(stacked, 1)._base is stacked
    critics = EnsembleMLP(members=2, in_features=3, out_features=1, hidden=(8,))
    assert "SliceBackward0" not in graph_node_names(critics(torch.randn(5, 3)))
    assert "SliceBackward0" in graph_node_names(critics(torch.randn(5, 3), members=1))


def test_a_one_column_layer_under_bf16_autocast_multiplies_in_bfloat16_like_baddbmm():
    torch.manual_seed(0)
    x, weight, bias = torch.randn(2, 64, 32), torch.randn(2, 32, 1, requires_grad=True), torch.randn(2, 1, 1)
    exact = torch.baddbmm(bias, x, weight)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        low = ensemble_linear(x.bfloat16(), weight, bias)
        reference = torch.baddbmm(bias, x.bfloat16(), weight)
    assert low.shape == exact.shape == (2, 64, 1)
    torch.testing.assert_close(low.float(), reference.float(), rtol=0.02, atol=0.1)
    assert (low.float() - exact).abs().max() > 1e-4  # the product was taken in bfloat16
    low.float().sum().backward()
    assert weight.grad.dtype == torch.float32 and weight.grad.shape == weight.shape
