"""CQL(H) in plain PyTorch, as Kumar et al.'s reference code writes it: the benchmark's reference.

Same networks (3x256 ReLU tanh-Gaussian actor, separate twin critics), same math and
hyperparameters as the project's ``method=cql``: N uniform, N current-policy and N next-policy
actions per state, each scored at ``s``; a log-sum-exp over the 3N of them; learned temperature.
Like the reference code it repeats every state N times and runs the policy on the copies. No
TorchRL, no TensorDict inside the step. It exists to show what a straightforward hand-written
loop achieves on this machine, not to be used for training.
"""

from __future__ import annotations

import copy
import math

import torch
import torch.nn.functional as F
from plain_td3bc import mlp
from tensordict import TensorDictBase

SCALE_MIN = 0.01  # the project's actor: scale = softplus(x + b) + 0.01, softplus(b) + 0.01 = 1


class PlainCQL:
    """``update(batch)`` reads observation ++ task_context, action, next reward / terminated."""

    def __init__(self, *, observation_dim: int, action_dim: int, hidden: tuple[int, ...] = (256, 256, 256),
                 actor_lr: float = 1e-4, critic_lr: float = 1e-4, gamma: float = 0.99, tau: float = 0.005,
                 num_random: int = 10, device: torch.device | str = "cpu") -> None:
        self.actor = mlp(observation_dim, 2 * action_dim, hidden).to(device)
        self.q1 = mlp(observation_dim + action_dim, 1, hidden).to(device)
        self.q2 = mlp(observation_dim + action_dim, 1, hidden).to(device)
        self.targets = [copy.deepcopy(n).requires_grad_(False) for n in (self.q1, self.q2)]
        self.log_alpha = torch.zeros((), requires_grad=True, device=device)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=actor_lr)
        self.critic_opt = torch.optim.Adam([*self.q1.parameters(), *self.q2.parameters()], lr=critic_lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=actor_lr)
        self.gamma, self.tau, self.num_random, self.action_dim = gamma, tau, num_random, action_dim
        self.scale_bias = math.log(math.expm1(1.0 - SCALE_MIN))

    def sample(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterized tanh-Gaussian action and its log-density."""
        loc, raw = self.actor(state).chunk(2, -1)
        scale = F.softplus(raw + self.scale_bias) + SCALE_MIN
        pre = loc + scale * torch.randn_like(loc)
        log_prob = (-0.5 * ((pre - loc) / scale) ** 2 - scale.log() - 0.5 * math.log(2 * math.pi)
                    - 2 * (math.log(2) - pre - F.softplus(-2 * pre))).sum(-1)
        return torch.tanh(pre), log_prob

    def update(self, batch: TensorDictBase) -> None:
        state = torch.cat([batch["observation"], batch["task_context"]], -1)
        next_state = torch.cat([batch["next", "observation"], batch["next", "task_context"]], -1)
        action, reward = batch["action"], batch["next", "reward"].squeeze(-1)
        not_done = (~batch["next", "terminated"]).float().squeeze(-1)
        n, k = state.shape[0], self.num_random
        alpha = self.log_alpha.detach().exp()
        with torch.no_grad():
            next_action, _ = self.sample(next_state)
            next_sa = torch.cat([next_state, next_action], -1)
            target = reward + self.gamma * not_done * torch.min(*(q(next_sa) for q in self.targets)).squeeze(-1)
            repeated, next_repeated = state.repeat_interleave(k, 0), next_state.repeat_interleave(k, 0)
            current, current_lp = self.sample(repeated)
            following, following_lp = self.sample(next_repeated)
            uniform = torch.empty(n * k, self.action_dim, device=state.device).uniform_(-1.0, 1.0)
        critic_loss = 0.0
        for q in (self.q1, self.q2):
            data_q = q(torch.cat([state, action], -1)).squeeze(-1)
            sampled = [q(torch.cat([repeated, a], -1)).view(n, k) for a in (uniform, current, following)]
            cat = torch.cat([sampled[0] + self.action_dim * math.log(2.0), sampled[1] - current_lp.view(n, k),
                             sampled[2] - following_lp.view(n, k)], 1)
            critic_loss = critic_loss + F.mse_loss(data_q, target) + (torch.logsumexp(cat, 1) - data_q).mean()
        pi, log_prob = self.sample(state)
        sa = torch.cat([state, pi], -1)
        actor_loss = (alpha * log_prob - torch.min(self.q1(sa), self.q2(sa)).squeeze(-1)).mean()
        alpha_loss = -(self.log_alpha * (log_prob.detach() - self.action_dim)).mean()
        for opt in (self.actor_opt, self.critic_opt, self.alpha_opt):
            opt.zero_grad()
        actor_grads = torch.autograd.grad(actor_loss, list(self.actor.parameters()))
        (critic_loss + alpha_loss).backward()
        for p, g in zip(self.actor.parameters(), actor_grads, strict=True):
            p.grad = g
        for opt in (self.actor_opt, self.critic_opt, self.alpha_opt):
            opt.step()
        with torch.no_grad():
            for target_net, net in zip(self.targets, (self.q1, self.q2), strict=True):
                for tp, p in zip(target_net.parameters(), net.parameters(), strict=True):
                    tp.lerp_(p, self.tau)
