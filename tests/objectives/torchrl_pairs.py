"""Helpers for testing a fused loss against the TorchRL loss it mirrors: shared weights, equal gradients."""

import torch
from tensordict import TensorDict
from torchrl.objectives import LossModule

from srtd_torchrl.modules import EnsembleMLP


def linear_layers(params: TensorDict) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """(weight [K, out, in], bias [K, out]) of each Linear in a TorchRL loss's stacked parameters, in order."""
    flat = params.flatten_keys(".")
    prefixes = sorted({k.rsplit(".", 1)[0] for k in flat.keys()}, key=lambda p: int(p.rsplit(".", 1)[1]))
    return [(flat[f"{p}.weight"], flat[f"{p}.bias"]) for p in prefixes]


@torch.no_grad()
def copy_critics(fused: LossModule, reference: LossModule) -> None:
    """Give the fused loss's ensemble critics and target critics the reference's stacked weights."""
    for net, params in ((fused.qvalue_network, reference.qvalue_network_params),
                        (fused.target_qvalue_network, reference.target_qvalue_network_params)):
        for (w, b), (ref_w, ref_b) in zip(zip(net.weights, net.biases, strict=True), linear_layers(params),
                                          strict=True):
            w.copy_(ref_w.transpose(1, 2))
            b.copy_(ref_b.unsqueeze(1))


@torch.no_grad()
def copy_params(net: torch.nn.Module, params: TensorDict) -> None:
    """Copy a TorchRL loss's functional parameters into a module of the same structure."""
    for p, ref in zip(net.parameters(), params.values(True, True), strict=True):
        p.copy_(ref)


def copy_td3bc_weights(fused: LossModule, reference: LossModule) -> None:
    """Give a fused TD3+BC loss the reference ``TD3BCLoss``'s online and target actor and critics."""
    copy_critics(fused, reference)
    copy_params(fused.actor_network, reference.actor_network_params)
    copy_params(fused.target_actor_network, reference.target_actor_network_params)


def assert_same_td3bc_weights(fused: LossModule, reference: LossModule, **tolerance: float) -> None:
    """The fused loss's online and target actor and critics equal the reference ``TD3BCLoss``'s."""
    for net, params in ((fused.qvalue_network, reference.qvalue_network_params),
                        (fused.target_qvalue_network, reference.target_qvalue_network_params)):
        for w, b, (ref_w, ref_b) in zip(net.weights, net.biases, linear_layers(params), strict=True):
            torch.testing.assert_close(w, ref_w.transpose(1, 2), **tolerance)
            torch.testing.assert_close(b, ref_b.unsqueeze(1), **tolerance)
    for net, params in ((fused.actor_network, reference.actor_network_params),
                        (fused.target_actor_network, reference.target_actor_network_params)):
        for p, ref in zip(net.parameters(), params.values(True, True), strict=True):
            torch.testing.assert_close(p, ref, **tolerance)


def assert_critic_grads_equal(loss: torch.Tensor, ref_loss: torch.Tensor, net: EnsembleMLP,
                              reference: LossModule) -> None:
    """The ensemble's weight and bias gradients of ``loss`` equal the reference critics' of ``ref_loss``."""
    ref_params = reference.qvalue_network_params
    ref_grads = TensorDict(dict(zip(ref_params.flatten_keys(".").keys(),
                                    torch.autograd.grad(ref_loss, list(ref_params.values(True, True))), strict=True)), [])
    grads = torch.autograd.grad(loss, [*net.weights, *net.biases], retain_graph=True)
    layers = linear_layers(ref_grads.unflatten_keys("."))
    for i, (ref_w, ref_b) in enumerate(layers):
        torch.testing.assert_close(grads[i], ref_w.transpose(1, 2))
        torch.testing.assert_close(grads[len(layers) + i], ref_b.unsqueeze(1))
