"""TD3+BC in plain PyTorch, as Fujimoto and Gu's TD3_BC code writes it: the benchmark's reference.

Same networks (3x256 ReLU, separate twin critics), same math and hyperparameters as the
project's ``method=td3bc``; no TorchRL, no TensorDict inside the step. It exists to show what
a straightforward hand-written loop achieves on this machine, not to be used for training.
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from torch import nn


def mlp(inputs: int, outputs: int, hidden: tuple[int, ...]) -> nn.Sequential:
    sizes = [inputs, *hidden]
    layers: list[nn.Module] = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(fan_in, fan_out), nn.ReLU()]
    return nn.Sequential(*layers, nn.Linear(sizes[-1], outputs))


class PlainTD3BC:
    """``update(batch)`` reads observation ++ task_context, action, next reward / terminated."""

    def __init__(self, *, observation_dim: int, action_dim: int, hidden: tuple[int, ...] = (256, 256, 256),
                 lr: float = 1e-4, gamma: float = 0.99, tau: float = 0.005, alpha: float = 2.5,
                 policy_noise: float = 0.2, noise_clip: float = 0.5, policy_delay: int = 2,
                 device: torch.device | str = "cpu") -> None:
        self.actor = mlp(observation_dim, action_dim, hidden).to(device)
        self.q1 = mlp(observation_dim + action_dim, 1, hidden).to(device)
        self.q2 = mlp(observation_dim + action_dim, 1, hidden).to(device)
        self.targets = [copy.deepcopy(n).requires_grad_(False) for n in (self.actor, self.q1, self.q2)]
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.critic_opt = torch.optim.Adam([*self.q1.parameters(), *self.q2.parameters()], lr=lr)
        self.gamma, self.tau, self.alpha = gamma, tau, alpha
        self.policy_noise, self.noise_clip, self.policy_delay = policy_noise, noise_clip, policy_delay
        self.iterations = 0

    def update(self, batch: TensorDictBase) -> None:
        state = torch.cat([batch["observation"], batch["task_context"]], -1)
        next_state = torch.cat([batch["next", "observation"], batch["next", "task_context"]], -1)
        action, reward = batch["action"], batch["next", "reward"]
        not_done = (~batch["next", "terminated"]).float()
        actor_t, q1_t, q2_t = self.targets
        with torch.no_grad():
            noise = (torch.randn_like(action) * self.policy_noise).clamp(-self.noise_clip, self.noise_clip)
            next_action = (torch.tanh(actor_t(next_state)) + noise).clamp(-1, 1)
            next_sa = torch.cat([next_state, next_action], -1)
            target = reward + self.gamma * not_done * torch.min(q1_t(next_sa), q2_t(next_sa))
        sa = torch.cat([state, action], -1)
        critic_loss = F.mse_loss(self.q1(sa), target) + F.mse_loss(self.q2(sa), target)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()
        self.iterations += 1
        if self.iterations % self.policy_delay == 0:
            pi = torch.tanh(self.actor(state))
            q = self.q1(torch.cat([state, pi], -1))
            actor_loss = -self.alpha / q.abs().mean().detach() * q.mean() + F.mse_loss(pi, action)
            self.actor_opt.zero_grad()
            actor_loss.backward()
            self.actor_opt.step()
            with torch.no_grad():
                for target_net, net in zip(self.targets, (self.actor, self.q1, self.q2), strict=True):
                    for tp, p in zip(target_net.parameters(), net.parameters(), strict=True):
                        tp.mul_(1 - self.tau).add_(self.tau * p)
