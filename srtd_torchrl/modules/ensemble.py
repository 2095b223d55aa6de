"""K independent MLPs evaluated as one batched network (fused twin critics).

TD3's two critics see the same input; as K separate ``nn.Linear`` stacks they cost 2K small
matrix multiplies per layer, each paying its own dispatch. Here the members' weights are
stacked (``[K, in, out]``), so every layer is one ``torch.baddbmm`` over all members and one
elementwise ReLU. A one-unit output layer (a critic's Q-value) is an elementwise product and
sum instead: as a one-column ``baddbmm`` it took 2.5x longer, forward and backward, at a paper
critic's ``[2, 1280, 256]`` on a 2-core AVX2 EPYC. Each member is He-initialized on its own,
exactly like K separate MLPs. With ``row_blocks`` a large enough float32 CPU batch runs on numpy's
one-thread BLAS instead (:func:`~srtd_torchrl.modules.row_threads.ensemble_over_row_blocks`).

Example:
    >>> import torch
    >>> critics = EnsembleMLP(members=2, in_features=5, out_features=1, hidden=(8, 8))
    >>> critics(torch.zeros(3, 4), torch.zeros(3, 1)).shape
    torch.Size([2, 3, 1])
    >>> critics(torch.zeros(3, 4), torch.zeros(3, 1), members=1).shape
    torch.Size([1, 3, 1])
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from srtd_torchrl.modules.normalization import ObservationNormalizer, normalized_concat
from srtd_torchrl.modules.row_threads import ensemble_over_row_blocks, row_blocks_apply


def ensemble_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """``x @ weight + bias`` for each member (``[K, N, in] x [K, in, out] + [K, 1, out]``), a one-column
    ``weight`` as an elementwise product and sum (in ``x``'s dtype, as autocast would multiply)."""
    if weight.shape[-1] == 1:
        return (x * weight.transpose(1, 2).to(x.dtype)).sum(-1, keepdim=True) + bias
    return torch.baddbmm(bias, x, weight)


def first_members(stacked: torch.Tensor, k: int) -> torch.Tensor:
    """The first ``k`` members of stacked parameters, as the tensor itself when ``k`` is all of them.

    A slice would make the backward pass allocate a zero-filled gradient of the full stack and
    copy into it, once per call: in CQL's chunked critic calls that was about 300 such
    copies per update.
    """
    return stacked if k == stacked.shape[0] else stacked[:k]


class EnsembleMLP(nn.Module):
    """``members`` ReLU MLPs over the concatenation of the inputs, output ``[members, *batch, out]``.

    Keyword Args:
        members: number of independent networks (2 for TD3's twin critics).
        in_features: size of the concatenated inputs.
        out_features: output size of each member.
        hidden: hidden layer sizes.
        normalizer: applied to the first input (the observation) first, when given.
        row_blocks: run float32 CPU batches in row blocks on numpy's one-thread BLAS where
            :func:`~srtd_torchrl.modules.row_threads.row_blocks_apply` holds (PyTorch's kernels otherwise).
    """

    def __init__(self, *, members: int, in_features: int, out_features: int, hidden: Sequence[int],
                 normalizer: ObservationNormalizer | None = None, row_blocks: bool = False) -> None:
        super().__init__()
        sizes = [in_features, *hidden, out_features]
        self.members, self.row_blocks = members, row_blocks
        self.normalizer = normalizer
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            weight = torch.empty(members, fan_in, fan_out)
            for member in weight:  # [in, out] is nn.Linear's weight transposed: same fan-in init
                nn.init.kaiming_normal_(member.T, nonlinearity="relu")
            self.weights.append(nn.Parameter(weight))
            self.biases.append(nn.Parameter(torch.zeros(members, 1, fan_out)))

    def forward(self, *inputs: torch.Tensor, members: int | None = None, detach: bool = False) -> torch.Tensor:
        """Apply the first ``members`` networks (all by default) to ``cat(inputs, -1)``.

        ``detach=True`` uses the parameters without tracking their gradients (gradients still
        flow to the inputs), as a critic inside an actor's loss.
        """
        x = self.network_input(*inputs)
        batch_shape = x.shape[:-1]
        k = self.members if members is None else members
        weights = [first_members(w, k) for w in self.weights]
        biases = [first_members(b, k) for b in self.biases]
        if detach:
            weights, biases = [w.detach() for w in weights], [b.detach() for b in biases]
        x = x.reshape(-1, x.shape[-1])
        if self.row_blocks and row_blocks_apply(x, [*weights, *biases]):
            return ensemble_over_row_blocks(x, weights, biases).reshape(k, *batch_shape, -1)
        x = x.unsqueeze(0).expand(k, -1, -1)
        last = len(weights) - 1
        for i, (weight, bias) in enumerate(zip(weights, biases, strict=True)):
            x = ensemble_linear(x, weight, bias)
            if i < last:
                x = torch.relu_(x)
        return x.reshape(k, *batch_shape, x.shape[-1])

    def network_input(self, *inputs: torch.Tensor) -> torch.Tensor:
        """What every member's first layer reads: the inputs concatenated, the first one normalized."""
        return normalized_concat(self.normalizer, inputs)
