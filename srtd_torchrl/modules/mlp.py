"""MLPs with He initialization (appendix Tables 1 and 3) that read several inputs at once.

Example:
    >>> import torch
    >>> net = ConcatMLP(make_mlp(5, 2, hidden=(8, 8)))
    >>> net(torch.zeros(3, 4), torch.zeros(3, 1)).shape
    torch.Size([3, 2])
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import nn
from torchrl.modules import MLP

from srtd_torchrl.modules.normalization import ObservationNormalizer, normalized_concat
from srtd_torchrl.modules.row_threads import mlp_over_row_blocks


def he_init(module: nn.Module) -> nn.Module:
    """He (Kaiming) normal weights and zero biases on every linear layer (paper: "He initialize")."""
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            nn.init.kaiming_normal_(layer.weight, nonlinearity="relu")
            nn.init.zeros_(layer.bias)
    return module


def make_mlp(in_features: int, out_features: int, *, hidden: Sequence[int]) -> MLP:
    """A TorchRL ``MLP`` with ``hidden`` layer sizes and ReLU, He-initialized.

    The ReLUs work in place on their layer's output (a linear layer's backward does not need
    it), which saves one allocation and one pass over memory per layer.
    """
    return he_init(MLP(in_features=in_features, out_features=out_features, num_cells=list(hidden),
                       activation_class=nn.ReLU, activation_kwargs={"inplace": True}))


class ConcatMLP(nn.Module):
    """Concatenates its inputs on the last dimension and applies ``net``.

    Args:
        net: the network over the concatenation.

    Keyword Args:
        normalizer: applied to the first input (the observation, given the second: the task context)
            first, when given.
        row_blocks: run ``net`` through :func:`~srtd_torchrl.modules.row_threads.mlp_over_row_blocks`
            (numpy's one-thread BLAS on blocks of rows, where that applies).
    """

    def __init__(self, net: nn.Module, *, normalizer: ObservationNormalizer | None = None,
                 row_blocks: bool = False) -> None:
        super().__init__()
        self.net = net
        self.normalizer = normalizer
        self.row_blocks = row_blocks

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        x = self.network_input(*inputs)
        return mlp_over_row_blocks(self.net, x) if self.row_blocks else self.net(x)

    def network_input(self, *inputs: torch.Tensor) -> torch.Tensor:
        """What ``net`` reads: the inputs concatenated, the first one normalized (given the second)."""
        return normalized_concat(self.normalizer, inputs)


BodyFactory = Callable[..., nn.Module]
"""``body(input_dim=, context_dim=, output_dim=, normalizer=) -> module(observation, task_context, *rest)``."""


def mlp_body(*, input_dim: int, context_dim: int, output_dim: int, hidden: Sequence[int] = (256, 256, 256),
             normalizer: ObservationNormalizer | None = None, row_blocks: bool = False) -> ConcatMLP:
    """The default body of actors and critics: an MLP over ``observation ++ task_context ++ rest``."""
    return ConcatMLP(make_mlp(input_dim + context_dim, output_dim, hidden=hidden), normalizer=normalizer,
                     row_blocks=row_blocks)
