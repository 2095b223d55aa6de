"""TD3+BC's gradients by hand, in row blocks: the critic step in one pool run, the actor step in two.

:class:`~srtd_torchrl.objectives.FusedTD3BCLoss` with row-block networks makes six pool runs of
:mod:`~srtd_torchrl.modules.row_threads` per update on average (the target actor, the target critics, the
critics, their backward; every other update the actor, the critic and two backward passes), each with
autograd's graph and the loss's small ops around it, on one core while the other waits. Yet every row's
squared TD error and its gradient depend on that row alone. So :meth:`RowBlockTD3BCGradients.qvalue`
takes each thread's rows through the target actor, the target critics, the target value, the critics
and their backward in one pool run. The actor's loss needs one number from the whole batch, TD3+BC's
``lambda = alpha / mean|Q|``, so :meth:`RowBlockTD3BCGradients.actor` makes two: the actor and the first
critic forward, then the backward through both.

Without autograd's graph, the blocks pay at batches where the networks' own row blocks do not
(``MIN_BLOCK_ROWS``): on the 2-core Zen 3 EPYC of ``benchmarks/README.md``, TD3+BC's update at batch
256 ran 1.12x faster on one thread than autograd's on PyTorch's kernels and 1.15x on two, and at 64
rows per thread 1.08-1.13x. So they apply from ``HAND_MIN_BLOCK_ROWS`` rows per thread.

The gradients are the loss's, as autograd computes them (``tests/objectives/test_td3bc_row_blocks.py``
compares them); their sums run in another order, so they agree to float32 rounding. A run stays
reproducible for a given thread count.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from srtd_torchrl.modules import EnsembleMLP, make_deterministic_actor
    >>> from srtd_torchrl.objectives import FusedTD3BCLoss
    >>> actor = make_deterministic_actor(observation_dim=3, context_dim=2, action_dim=2, hidden=(8,), row_blocks=True)
    >>> critics = EnsembleMLP(members=2, in_features=7, out_features=1, hidden=(8,), row_blocks=True)
    >>> gradients = RowBlockTD3BCGradients(FusedTD3BCLoss(actor, critics))
    >>> n = 256
    >>> td = TensorDict({"observation": torch.randn(n, 3), "task_context": torch.zeros(n, 2),
    ...     "action": torch.zeros(n, 2), "next": {"observation": torch.randn(n, 3),
    ...     "task_context": torch.zeros(n, 2), "reward": torch.ones(n, 1),
    ...     "terminated": torch.zeros(n, 1, dtype=torch.bool)}}, [n])
    >>> gradients.applies(td)
    True
    >>> loss = gradients.qvalue(td)
    >>> critics.weights[0].grad.shape
    torch.Size([2, 7, 8])
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from tensordict import TensorDictBase
from torch import nn
from torch.profiler import record_function

from srtd_torchrl.modules.agents import TanhOutput
from srtd_torchrl.modules.ensemble import EnsembleMLP
from srtd_torchrl.modules.mlp import ConcatMLP
from srtd_torchrl.modules.row_threads import (
    LayerGradients,
    backward_layers,
    first_parts,
    forward_layers,
    linear_layers,
    row_blocks_apply,
    run_row_blocks,
    take_cores,
)
from srtd_torchrl.objectives.fused_td3bc import FusedTD3BCLoss

HAND_MIN_BLOCK_ROWS = 32  # rows per thread from which the by-hand step applies (measured down to 32: 1.13x)
PROFILE_LABEL = "RowBlockTD3BCGradients"  # torch.profiler's name for the pool runs, numpy's products inside


@dataclasses.dataclass
class _Layers:
    """A network's layers as numpy views of its parameters, per member: weights ``[in, out]`` for the forward
    and ``[out, in]`` for the backward, biases; ``stacked`` for an ensemble's ``[K, in, out]`` weights."""

    forward: list[list[np.ndarray]]
    backward: list[list[np.ndarray]]
    biases: list[list[np.ndarray]]
    params: list[tuple[nn.Parameter, nn.Parameter]]
    stacked: bool
    pointers: tuple[int, ...] = dataclasses.field(init=False)  # where the parameters' data was

    def __post_init__(self) -> None:
        self.pointers = _data_pointers(self.params)

    @classmethod
    def of(cls, network: ConcatMLP | EnsembleMLP) -> _Layers:
        if isinstance(network, EnsembleMLP):
            params = list(zip(network.weights, network.biases, strict=True))
            weights = [w.detach().numpy() for w, _ in params]
            members = range(network.members)
            return cls(forward=[[w[k] for w in weights] for k in members],
                       backward=[[w[k].T for w in weights] for k in members],
                       biases=[[b.detach().numpy()[k] for _, b in params] for k in members], params=params,
                       stacked=True)
        params = [(layer.weight, layer.bias) for layer in linear_layers(network.net)]
        return cls(forward=[[w.detach().numpy().T for w, _ in params]],
                   backward=[[w.detach().numpy() for w, _ in params]],
                   biases=[[b.detach().numpy() for _, b in params]], params=params, stacked=False)

    def current(self) -> bool:
        """Whether the views still show the parameters (which a ``.data`` assignment, say ``.double()``, moves)."""
        return _data_pointers(self.params) == self.pointers

    def widths(self) -> list[int]:
        return [w.shape[1] for w in self.forward[0]]

    def gradient_sums(self, blocks: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per-block gradients of every weight and bias, ``[blocks, *parameter.shape]``, not zeroed: each block's
        first part writes them (every block has rows: :meth:`RowBlockTD3BCGradients.applies`)."""
        return ([np.empty((blocks, *w.shape), np.float32) for w, _ in self.params],
                [np.empty((blocks, *b.shape), np.float32) for _, b in self.params])

    def sums(self, weights: list[np.ndarray], biases: list[np.ndarray], j: int, k: int, *, first: bool
             ) -> LayerGradients:
        """Block ``j``'s gradient sums of member ``k``, as :func:`backward_layers` writes (``first``: the block's
        first part) or adds into them."""
        index = (j, k) if self.stacked else (j,)
        return LayerGradients(weights=[g[index] for g in weights], biases=[g[index] for g in biases],
                              stacked=self.stacked, products=[None] * len(weights), first=first)

    def set_gradients(self, weights: list[np.ndarray], biases: list[np.ndarray]) -> None:
        """Every parameter's ``.grad``: its blocks' gradients summed."""
        for (weight, bias), gw, gb in zip(self.params, weights, biases, strict=True):
            weight.grad, bias.grad = (torch.from_numpy(g[0] if len(g) == 1 else g.sum(0)) for g in (gw, gb))


def _data_pointers(params: list[tuple[nn.Parameter, nn.Parameter]]) -> tuple[int, ...]:
    return tuple(t.data_ptr() for pair in params for t in pair)


def _hidden(rows: int, layers: _Layers) -> list[np.ndarray]:
    return [np.empty((rows, width), np.float32) for width in layers.widths()]


def _array(t: torch.Tensor) -> np.ndarray:
    return t.detach().contiguous().numpy()


class RowBlockTD3BCGradients:
    """The gradients of a :class:`~srtd_torchrl.objectives.FusedTD3BCLoss`'s two losses, by hand in row blocks.

    It applies to the loss itself (a subclass may change the math: it keeps autograd), with
    ``reduction="mean"`` and ``precision="fp32"``, whose actor is ``tanh`` of a default MLP body and whose
    critics are an :class:`~srtd_torchrl.modules.EnsembleMLP`, all built with ``row_blocks``; and to
    batches that the row blocks take (:func:`~srtd_torchrl.modules.row_threads.row_blocks_apply`) from
    ``HAND_MIN_BLOCK_ROWS`` rows per thread.
    :meth:`applies` says whether a batch's gradients come from here; the caller uses autograd otherwise.

    Args:
        loss: the loss whose networks it reads (each call reads their current parameters).
    """

    def __init__(self, loss: FusedTD3BCLoss) -> None:
        self.loss = loss
        self._layers: dict[int, _Layers] = {}
        self._params = [p for net in (loss.actor_network, loss.qvalue_network) for p in net.parameters()]
        networks = [loss.actor_network.module, loss.target_actor_network.module]
        self._supported = (
            type(loss) is FusedTD3BCLoss and loss.reduction == "mean" and loss.precision == "fp32"
            and all(isinstance(m, TanhOutput) and isinstance(m.body, ConcatMLP) and m.body.row_blocks
                    and linear_layers(m.body.net) is not None for m in networks)
            and all(isinstance(c, EnsembleMLP) and c.row_blocks
                    for c in (loss.qvalue_network, loss.target_qvalue_network)))

    def applies(self, td: TensorDictBase) -> bool:
        """Whether :meth:`qvalue` and :meth:`actor` compute ``td``'s gradients (``[B, features]`` float32 CPU
        entries, rewards and terminations ``[B, 1]``, ``HAND_MIN_BLOCK_ROWS`` rows per thread)."""
        if not self._supported:
            return False
        keys, action = self.loss.tensor_keys, td.get(self.loss.tensor_keys.action)
        rows = action.shape[0]
        entries = [*self.loss._state(td), *self.loss._state(td, "next")]
        ends = [td.get(("next", keys.reward)), td.get(("next", keys.terminated))]
        return (all(t.dim() == 2 and t.shape[0] == rows for t in entries) and action.dim() == 2
                and all(t.shape == (rows, 1) for t in ends) and ends[1].dtype == torch.bool
                and row_blocks_apply(action, [*entries, ends[0], *self._params], min_block_rows=HAND_MIN_BLOCK_ROWS))

    @torch.no_grad()
    def qvalue(self, td: TensorDictBase) -> torch.Tensor:
        """The critics' loss, ``sum_k mean_b (Q_k(s, a) - y)^2``; each critic parameter's ``.grad`` set to its
        gradient. The target policy's noise is drawn first, as the loss draws it."""
        loss, keys = self.loss, self.loss.tensor_keys
        action = td.get(keys.action)
        noise = _array(loss._smoothing_noise(action))
        actor, critics = loss.target_actor_network.module.body, loss.qvalue_network
        targets = loss.target_qvalue_network
        next_state = loss._state(td, "next")
        actor_in = _array(actor.network_input(*next_state))
        target_in = _array(targets.network_input(*next_state, torch.empty_like(action)))  # actions: in the blocks
        critic_in = _array(critics.network_input(*loss._state(td), action))
        reward = _array(td.get(("next", keys.reward)))
        discount = _array(loss.gamma * (~td.get(("next", keys.terminated))).float())
        rows, threads = action.shape[0], take_cores()
        actor_layers, target_layers, critic_layers = (self._layers_of(net) for net in (actor, targets, critics))
        weight_sums, bias_sums = critic_layers.gradient_sums(threads)
        first = first_parts(rows, threads)
        squared = np.zeros(threads)
        next_action_columns = slice(actor_in.shape[1], target_in.shape[1])

        def block(j: int, part: slice) -> None:
            n = part.stop - part.start
            outs = _hidden(n, actor_layers)
            forward_layers(actor_in[part], actor_layers.forward[0], actor_layers.biases[0], outs)
            next_action = target_in[part, next_action_columns]
            np.tanh(outs[-1], out=next_action)
            next_action += noise[part]
            np.clip(next_action, loss.min_action, loss.max_action, out=next_action)
            next_value = None
            for k in range(targets.members):
                outs = _hidden(n, target_layers)
                forward_layers(target_in[part], target_layers.forward[k], target_layers.biases[k], outs)
                next_value = outs[-1] if next_value is None else np.minimum(next_value, outs[-1], out=next_value)
            target = reward[part] + discount[part] * next_value
            for k in range(critics.members):
                outs = _hidden(n, critic_layers)
                forward_layers(critic_in[part], critic_layers.forward[k], critic_layers.biases[k], outs)
                error = outs[-1] - target
                squared[j] += float(np.dot(error[:, 0], error[:, 0]))
                backward_layers(error * (2.0 / rows), [critic_in[part], *outs[:-1]], critic_layers.backward[k],
                                sums=critic_layers.sums(weight_sums, bias_sums, j, k, first=part.start in first))

        with record_function(PROFILE_LABEL):
            run_row_blocks(block, rows, threads)
        critic_layers.set_gradients(weight_sums, bias_sums)
        return torch.tensor(squared.sum() / rows, dtype=torch.float32)

    @torch.no_grad()
    def actor(self, td: TensorDictBase) -> torch.Tensor:
        """The actor's loss, ``mean_b(-lambda Q_1(s, pi(s)) + mean((pi(s) - a)^2))`` with ``lambda = alpha /
        mean|Q_1|``; each actor parameter's ``.grad`` set to its gradient (the critics get none)."""
        loss = self.loss
        action = td.get(loss.tensor_keys.action)
        actor, critics = loss.actor_network.module.body, loss.qvalue_network
        state = loss._state(td)
        actor_in = _array(actor.network_input(*state))
        critic_in = _array(critics.network_input(*state, torch.empty_like(action)))  # pi(s): in the blocks
        data_action = _array(action)
        (rows, width), threads = action.shape, take_cores()
        actor_layers, critic_layers = self._layers_of(actor), self._layers_of(critics)
        actor_outs, critic_outs = _hidden(rows, actor_layers), _hidden(rows, critic_layers)
        totals = np.zeros((3, threads))  # per block: sum |Q_1|, sum Q_1, sum of squared action errors
        policy_columns = slice(actor_in.shape[1], critic_in.shape[1])

        def forward(j: int, part: slice) -> None:
            forward_layers(actor_in[part], actor_layers.forward[0], actor_layers.biases[0],
                           [o[part] for o in actor_outs])
            policy_action = critic_in[part, policy_columns]
            np.tanh(actor_outs[-1][part], out=policy_action)
            forward_layers(critic_in[part], critic_layers.forward[0], critic_layers.biases[0],
                           [o[part] for o in critic_outs])
            q, error = critic_outs[-1][part, 0], (policy_action - data_action[part]).ravel()
            totals[:, j] += (float(np.abs(q).sum()), float(q.sum()), float(np.dot(error, error)))

        with record_function(PROFILE_LABEL):
            run_row_blocks(forward, rows, threads)
        lmbd = loss.alpha / (totals[0].sum() / rows)
        weight_sums, bias_sums = actor_layers.gradient_sums(threads)
        first = first_parts(rows, threads)

        def backward(j: int, part: slice) -> None:
            policy_action = critic_in[part, policy_columns]
            g_q = np.full((part.stop - part.start, 1), -lmbd / rows, np.float32)
            g_action = backward_layers(g_q, [critic_in[part], *(o[part] for o in critic_outs[:-1])],
                                       critic_layers.backward[0], sums=None,
                                       input_weight=critic_layers.backward[0][0][:, policy_columns])
            g_action += (policy_action - data_action[part]) * (2.0 / (rows * width))
            g_action *= 1.0 - policy_action * policy_action  # through the tanh
            backward_layers(g_action, [actor_in[part], *(o[part] for o in actor_outs[:-1])],
                            actor_layers.backward[0],
                            sums=actor_layers.sums(weight_sums, bias_sums, j, 0, first=part.start in first))

        with record_function(PROFILE_LABEL):
            run_row_blocks(backward, rows, threads)
        actor_layers.set_gradients(weight_sums, bias_sums)
        return torch.tensor(-lmbd * totals[1].sum() / rows + totals[2].sum() / (rows * width), dtype=torch.float32)

    def _layers_of(self, network: ConcatMLP | EnsembleMLP) -> _Layers:
        """``network``'s :class:`_Layers`, made again only when its parameters moved."""
        layers = self._layers.get(id(network))
        if layers is None or not layers.current():
            layers = self._layers[id(network)] = _Layers.of(network)
        return layers
