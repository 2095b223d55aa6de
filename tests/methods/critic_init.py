"""What the methods' tests share about how the twin critics start."""

import torch

from srtd_torchrl.modules import BodyEnsemble, EnsembleMLP


def assert_independently_he_initialized(method, fan_in: int) -> None:
    """The two critics' ``fan_in -> fan_in`` hidden weights differ and sit at He's std within 5%.

    For Soft-Mod critics (a ``BodyEnsemble``), those weights are each critic's modules.
    """
    critics = method.loss_module.qvalue_network
    if isinstance(critics, BodyEnsemble):  # stacked bodies: [critic, layer, module, in, out]
        weights = critics.module_weight.detach().flatten(1)
    elif isinstance(critics, EnsembleMLP):  # the fused losses keep their critics as one ensemble
        weights = critics.weights[1].detach().flatten(1)
    else:  # TorchRL's losses keep stacked copies of one critic's parameters
        weights = method.loss_module.qvalue_network_params.get(("module", "net", "2", "weight")).detach().flatten(1)
    stds = weights.std(dim=1)
    assert weights.shape[0] == 2 and not torch.equal(weights[0], weights[1])
    assert torch.allclose(stds, torch.full_like(stds, (2 / fan_in) ** 0.5), rtol=0.05)
