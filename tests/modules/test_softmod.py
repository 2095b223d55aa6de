import torch

from srtd_torchrl.modules import SoftModularBody


def body():
    torch.manual_seed(0)
    return SoftModularBody(input_dim=6, context_dim=3, output_dim=2, layers=3, modules=4, hidden=16, representation=8)


def test_routing_weights_are_a_distribution_per_layer_and_module():
    net = body()
    obs, ctx = torch.randn(5, 6), torch.eye(3)[[0, 1, 2, 0, 1]]
    routes = net.routing(obs, ctx)
    assert len(routes) == 2
    for route in routes:
        assert route.shape == (5, 4, 4) and (route >= 0).all()
        torch.testing.assert_close(route.sum(-1), torch.ones(5, 4))


def test_routing_and_output_change_with_the_task():
    net = body()
    obs = torch.randn(1, 6).expand(3, 6)
    ctx = torch.eye(3)
    routes = net.routing(obs, ctx)[0]
    assert not torch.allclose(routes[0], routes[1]) and not torch.allclose(routes[1], routes[2])
    out = net(obs, ctx)
    assert out.shape == (3, 2) and not torch.allclose(out[0], out[1])


def test_critic_call_reads_the_action_too():
    net = SoftModularBody(input_dim=6 + 2, context_dim=3, output_dim=1, hidden=8, representation=4)
    assert net(torch.randn(4, 6), torch.eye(3)[[0, 1, 2, 0]], torch.randn(4, 2)).shape == (4, 1)


def test_each_module_is_he_initialized_for_its_own_fan_in():
    torch.manual_seed(0)
    net = SoftModularBody(input_dim=6, context_dim=3, output_dim=1, layers=3, modules=4, hidden=64, representation=8)
    he_std = (2 / 64) ** 0.5  # a module is a [64, 64] layer (appendix: "He initialize")
    stds = net.module_weight.detach().flatten(0, 1).std(dim=(1, 2))
    assert stds.shape == (12,) and torch.allclose(stds, torch.full_like(stds, he_std), rtol=0.1)
    assert (net.module_bias == 0).all()
