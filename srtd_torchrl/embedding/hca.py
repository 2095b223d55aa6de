"""SRTD+HCA: transition quality from hindsight credit assignment (appendix C.3, eq. 3).

``A(s, a) = (1 - pi(a | s) / pi_z(a | s, R)) * R`` with ``R`` the discounted return-to-go of the
transition, ``pi`` a behaviour-cloned policy and ``pi_z`` a return-conditioned one, both Gaussian
MLPs over ``observation ++ task one-hot`` fitted by maximum likelihood on the mix. Where
knowing the return makes the action more likely (``pi_z > pi``: the action helped bring that
return about), the ratio is below 1 and the advantage has the return's sign; where it makes the
action less likely (``pi_z < pi``), the advantage has the opposite sign, as in Harutyunyan et
al. (2019). The density ratio is clipped at
``ratio_clip`` for stability. Unlike the episodic return, this varies inside an episode, which is
what MIX-EPI data needs.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> n = 64
    >>> data = TensorDict({"observation": torch.randn(n, 3), "action": torch.rand(n, 2) * 2 - 1,
    ...     "task_id": torch.zeros(n, dtype=torch.int64), "global_episode": torch.arange(n) // 8,
    ...     "next": {"reward": torch.rand(n, 1)}}, [n])
    >>> hindsight_quality(data, num_tasks=1, steps=5, hidden=(8,), batch_size=16).shape
    torch.Size([64, 1])
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torch import nn

from srtd_torchrl.data.quality import discounted_return_to_go
from srtd_torchrl.data.samplers import episode_ids
from srtd_torchrl.modules.mlp import make_mlp


class _GaussianPolicy(nn.Module):
    def __init__(self, in_features: int, action_dim: int, hidden: Sequence[int]) -> None:
        super().__init__()
        self.net = make_mlp(in_features, 2 * action_dim, hidden=hidden)

    def log_prob(self, inputs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        loc, log_scale = self.net(inputs).chunk(2, dim=-1)
        dist = torch.distributions.Normal(torch.tanh(loc), log_scale.clamp(-5.0, 2.0).exp())
        return dist.log_prob(action).sum(-1)


def hindsight_quality(
    data: TensorDictBase, *, num_tasks: int, gamma: float = 0.99, hidden: Sequence[int] = (256, 256),
    steps: int = 2000, batch_size: int = 256, lr: float = 3e-4, ratio_clip: float = 10.0, seed: int = 0,
) -> torch.Tensor:
    """``[N, 1]`` hindsight advantages of every transition of ``data``."""
    gen = torch.Generator().manual_seed(seed)
    returns = discounted_return_to_go(data.get(("next", "reward")).squeeze(-1), episode_ids(data), gamma=gamma)
    scaled = (returns / returns.abs().max().clamp_min(1e-6)).unsqueeze(-1)
    state = torch.cat([data.get("observation"), nn.functional.one_hot(data.get("task_id"), num_tasks).float()], -1)
    action = data.get("action")
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        behaviour = _GaussianPolicy(state.shape[-1], action.shape[-1], hidden)
        conditioned = _GaussianPolicy(state.shape[-1] + 1, action.shape[-1], hidden)
    optimizer = torch.optim.Adam([*behaviour.parameters(), *conditioned.parameters()], lr=lr)
    for _ in range(steps):
        idx = torch.randint(0, len(state), (min(batch_size, len(state)),), generator=gen)
        nll = -(behaviour.log_prob(state[idx], action[idx])
                + conditioned.log_prob(torch.cat([state[idx], scaled[idx]], -1), action[idx])).mean()
        optimizer.zero_grad(set_to_none=True)
        nll.backward()
        optimizer.step()
    with torch.no_grad():
        log_ratio = behaviour.log_prob(state, action) - conditioned.log_prob(torch.cat([state, scaled], -1), action)
        ratio = log_ratio.clamp(max=torch.log(torch.tensor(ratio_clip))).exp()
        return ((1.0 - ratio) * returns).unsqueeze(-1)  # eq. (3)
