"""K copies of any body evaluated as one vmapped network: the fused losses' critic for any body.

:class:`~srtd_torchrl.modules.EnsembleMLP` batches MLP critics by hand. A body of another
shape (Soft Modularization, a user's own) gets the same call here: ``members`` bodies are built
independently (each with its own initialization), their parameters are stacked to ``[K, ...]``
and one ``torch.vmap`` of ``functional_call`` evaluates all of them. So the fused TD3+BC and
CQL losses, which call their critics as ``critics(observation, context, action, members=,
detach=) -> [K, *batch, 1]``, run with any body.

Example:
    >>> import torch
    >>> from functools import partial
    >>> from srtd_torchrl.modules import SoftModularBody
    >>> body = partial(SoftModularBody, layers=2, modules=2, hidden=8, representation=4)
    >>> critics = BodyEnsemble(body=body, members=2, input_dim=5, context_dim=3, output_dim=1)
    >>> critics(torch.zeros(6, 3), torch.eye(3)[[0, 1, 2, 0, 1, 2]], torch.zeros(6, 2)).shape
    torch.Size([2, 6, 1])
    >>> critics(torch.zeros(4, 6, 3), torch.zeros(4, 6, 3), torch.zeros(4, 6, 2), members=1).shape
    torch.Size([1, 4, 6, 1])
"""

from __future__ import annotations

import copy

import torch
from torch import nn
from torch.func import functional_call, stack_module_state

from srtd_torchrl.modules.ensemble import first_members
from srtd_torchrl.modules.mlp import BodyFactory
from srtd_torchrl.modules.normalization import ObservationNormalizer


def _attribute(name: str) -> str:
    """A body's parameter name as an attribute name of the ensemble (``a.0.weight`` -> ``a__0__weight``)."""
    return name.replace(".", "__")


class BodyEnsemble(nn.Module):
    """``members`` independently initialized copies of ``body``, output ``[members, *batch, out]``.

    Keyword Args:
        body: ``body(input_dim=, context_dim=, output_dim=) -> module(observation, task_context, *rest)``,
            e.g. a partial of :class:`~srtd_torchrl.modules.SoftModularBody`; each member's output
            is ``[N, output_dim]`` for ``[N, *]`` inputs.
        members: number of copies (2 for twin critics).
        input_dim: size of ``observation ++ rest`` (plus the action, for critics).
        context_dim: size of ``task_context``.
        output_dim: output size of each member.
        normalizer: applied to the observation before it reaches the members, when given.
    """

    def __init__(self, *, body: BodyFactory, members: int, input_dim: int, context_dim: int, output_dim: int,
                 normalizer: ObservationNormalizer | None = None) -> None:
        super().__init__()
        if members < 1:
            raise ValueError(f"members: got {members}, expected at least 1")
        bodies = [body(input_dim=input_dim, context_dim=context_dim, output_dim=output_dim) for _ in range(members)]
        params, buffers = stack_module_state(bodies)
        self.members = members
        self.normalizer = normalizer
        self._param_names = list(params)
        self._buffer_names = list(buffers)
        for name, value in params.items():
            self.register_parameter(_attribute(name), nn.Parameter(value.detach().clone()))
        for name, value in buffers.items():
            self.register_buffer(_attribute(name), value.clone())
        # The structure the stacked tensors are called through; on "meta", it holds no data of its own.
        object.__setattr__(self, "_template", copy.deepcopy(bodies[0]).to("meta"))

    def forward(self, *inputs: torch.Tensor, members: int | None = None, detach: bool = False) -> torch.Tensor:
        """Apply the first ``members`` copies (all by default) to ``inputs`` (observation first).

        The inputs share their leading batch dimensions, which the members see flattened.
        ``detach=True`` uses the parameters without tracking their gradients (gradients still
        flow to the inputs), as a critic inside an actor's loss.
        """
        k = self.members if members is None else members
        if not 1 <= k <= self.members:
            raise ValueError(f"members: got {members}, expected 1 to {self.members}")
        first, *rest = inputs
        if self.normalizer is not None:
            first = self.normalizer(first, rest[0])
        batch_shape = first.shape[:-1]
        flat = tuple(x.reshape(-1, x.shape[-1]) for x in (first, *rest))
        params = {name: first_members(getattr(self, _attribute(name)), k) for name in self._param_names}
        if detach:
            params = {name: value.detach() for name, value in params.items()}
        buffers = {name: first_members(getattr(self, _attribute(name)), k) for name in self._buffer_names}
        template = self._template

        def member(p: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> torch.Tensor:
            return functional_call(template, (p, b), flat)

        out = torch.vmap(member)(params, buffers)
        return out.reshape(k, *batch_shape, out.shape[-1])
