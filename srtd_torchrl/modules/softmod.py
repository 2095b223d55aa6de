"""Soft Modularization (Yang et al. 2020): a modular base network routed per task.

The base network embeds the input, then passes it through ``layers`` modular layers of
``modules`` modules each (``hidden`` units, ReLU). Between consecutive layers, a routing
network turns ``relu(state_embedding * task_embedding)`` (both ``representation`` wide) into a
soft routing matrix per layer: row ``j`` is a distribution over the previous layer's modules
and says how much of each feeds module ``j``. The last layer's modules are summed and mapped
to the output. Appendix B.3: 3 layers of 4 modules, 256 hidden units, representation 256.

It is a *body*: ``body(observation, task_context, *rest)``, the same call as
:class:`~srtd_torchrl.modules.mlp.ConcatMLP`, so actors and critics can use either.

Example:
    >>> import torch
    >>> body = SoftModularBody(input_dim=5, context_dim=3, output_dim=2, hidden=16, representation=8)
    >>> body(torch.zeros(4, 3), torch.eye(3)[[0, 1, 2, 0]], torch.zeros(4, 2)).shape
    torch.Size([4, 2])
    >>> body.routing(torch.zeros(4, 3), torch.eye(3)[[0, 1, 2, 0]], torch.zeros(4, 2))[0].sum(-1)[0]
    tensor([1., 1., 1., 1.], grad_fn=<SelectBackward0>)
"""

from __future__ import annotations

import torch
from torch import nn

from srtd_torchrl.modules.mlp import he_init
from srtd_torchrl.modules.normalization import ObservationNormalizer
from srtd_torchrl.settings import PositiveInt, checked


@checked
class SoftModularBody(nn.Module):
    """A soft-modular network over ``observation ++ rest``, routed by ``task_context``.

    Keyword Args:
        input_dim: size of ``observation ++ rest`` (observation, plus the action for critics).
        context_dim: size of ``task_context``.
        output_dim: output size.
        layers: modular layers.
        modules: modules per layer.
        hidden: units of each module.
        representation: size of the state and task embeddings that drive the routing.
        normalizer: applied to the observation first, when given.
    """

    def __init__(self, *, input_dim: int, context_dim: int, output_dim: int, layers: PositiveInt = 3,
                 modules: PositiveInt = 4, hidden: PositiveInt = 256, representation: PositiveInt = 256,
                 normalizer: ObservationNormalizer | None = None) -> None:
        super().__init__()
        self.layers, self.modules_per_layer = layers, modules
        self.normalizer = normalizer
        self.state_embedding = nn.Sequential(nn.Linear(input_dim, representation), nn.ReLU())
        self.task_embedding = nn.Linear(context_dim, representation)
        self.base_input = nn.Sequential(nn.Linear(input_dim, hidden), nn.ReLU())
        self.module_weight = nn.Parameter(torch.empty(layers, modules, hidden, hidden))
        self.module_bias = nn.Parameter(torch.zeros(layers, modules, hidden))
        self.routers = nn.ModuleList(
            nn.Sequential(nn.ReLU(), nn.Linear(representation, representation), nn.ReLU(),
                          nn.Linear(representation, modules * modules))
            for _ in range(layers - 1)
        )
        self.head = nn.Linear(hidden, output_dim)
        for layer in range(layers):  # each module is a [hidden_in, hidden_out] layer: fan-in = hidden
            for module in range(modules):
                nn.init.kaiming_normal_(self.module_weight[layer, module].T, nonlinearity="relu")
        he_init(self)

    def _inputs(self, observation: torch.Tensor, task_context: torch.Tensor, rest: tuple[torch.Tensor, ...]
                ) -> torch.Tensor:
        if self.normalizer is not None:
            observation = self.normalizer(observation, task_context)
        return torch.cat([observation, *rest], dim=-1)

    def routing(self, observation: torch.Tensor, task_context: torch.Tensor, *rest: torch.Tensor
                ) -> list[torch.Tensor]:
        """The ``layers - 1`` routing matrices ``[B, modules, modules]`` (rows sum to 1)."""
        x = self._inputs(observation, task_context, rest)
        mixed = self.state_embedding(x) * self.task_embedding(task_context)
        m = self.modules_per_layer
        return [router(mixed).view(-1, m, m).softmax(-1) for router in self.routers]

    def forward(self, observation: torch.Tensor, task_context: torch.Tensor, *rest: torch.Tensor) -> torch.Tensor:
        x = self._inputs(observation, task_context, rest)
        routes = self.routing(observation, task_context, *rest)
        base = self.base_input(x)
        # unbind, not indexing: indexing's backward zero-fills a whole [layers, ...] gradient per layer
        weights, biases = self.module_weight.unbind(0), self.module_bias.unbind(0)
        out = torch.relu(torch.einsum("bh,mhk->bmk", base, weights[0]) + biases[0])
        for layer, route in enumerate(routes, start=1):
            mixed = torch.einsum("bjm,bmh->bjh", route, out)  # module j reads sum_m route[j, m] * out_m
            out = torch.relu(torch.einsum("bjh,jhk->bjk", mixed, weights[layer]) + biases[layer])
        return self.head(out.sum(1))
