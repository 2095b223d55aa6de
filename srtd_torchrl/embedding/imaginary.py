"""SRTD+ID: imaginary demonstrations from the trained skill and task decoders (Algorithm 1).

For a real transition ``t`` with task embedding ``z_t``: ``a~ = p_phi(s_t, z_t)`` and
``(s~', r~) = p_theta(s_t, a~, z_t)`` (the skill decoder reads ``z`` where it was trained on
``b``; skill regularization is what aligns the two). Two ways to choose what to imagine:

* ``mode="paper"`` (default, appendix B.4): one step from ``round(amount * N)`` real
  transitions drawn at random; ``amount`` 0.5 ("half size to the offline dataset");
* ``mode="authors"`` (the authors' code): ``rollout_steps`` (4) imagined steps from every real
  transition that does not end its episode. Only the skill latent is perturbed:
  ``a~ = p_phi(s, z + N(0, noise_std^2))``, while the task decoder reads the clean ``z``:
  ``(s~', r~) = p_theta(s, a~, z)``. Along the rollout ``z`` is re-encoded from the window that
  the imagined steps extend (the evaluator's rolling window, started on the real window of
  ``tau_t``), and each imagined transition stores the clean ``z`` of its step as its
  ``task_context`` and the next step's as its ``("next", "task_context")``.

In ``paper`` mode an imagined transition is generated under one embedding, so both its
``task_context`` and its ``("next", "task_context")`` are that embedding. Either way it has every
key of the dataset format (``episode`` and ``behavior_id`` -1, no reward from the env, never
done) and ``imagined`` True.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from srtd_torchrl.embedding.learner import EmbeddingLearner
    >>> learner = EmbeddingLearner(observation_dim=3, action_dim=2, n=2, skill_hidden=(8,), task_hidden=(8,))
    >>> n = 10
    >>> data = TensorDict({"observation": torch.randn(n, 3), "task_context": torch.randn(n, 4),
    ...     "task_id": torch.zeros(n, dtype=torch.int64), "step_count": torch.arange(n)}, [n])
    >>> fake = imaginary_demonstrations(data, learner, amount=0.5, seed=0)
    >>> fake.batch_size, bool(fake[IMAGINED].all())
    (torch.Size([5]), True)
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from srtd_torchrl.data.samplers import transition_episode_bounds, window_index
from srtd_torchrl.embedding.conditioning import RollingWindowContext
from srtd_torchrl.embedding.learner import EmbeddingLearner
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.modules import TASK_CONTEXT

IMAGINED = "imagined"
MODES = ("paper", "authors")


@torch.no_grad()
def imaginary_demonstrations(
    data: TensorDictBase, learner: EmbeddingLearner, *, mode: str = "paper", amount: float = 0.5,
    noise_std: float = 0.1, rollout_steps: int = 4, seed: int = 0,
) -> TensorDict:
    """Imagined transitions from the real, ``task_context``-annotated ``data``."""
    if learner.skill_decoder is None:
        raise SrtdError("conf/method", "imaginary", "needs the skill decoder: use srtd_id (SRTD), not TE")
    if mode not in MODES:
        raise SrtdError("conf/method", "imaginary.mode", f"got {mode!r}, expected one of {MODES}")
    gen = torch.Generator().manual_seed(seed)
    if mode == "paper":
        size = data.batch_size[0]
        source = torch.randperm(size, generator=gen)[: round(amount * size)].sort().values
        latent = data.get(TASK_CONTEXT)[source]
        observation = data.get("observation")[source]
        action = learner.skill_decoder(observation, latent).clamp(-1.0, 1.0)
        next_observation, reward = learner.task_decoder(observation, action, latent)
        return _transitions(observation, action, next_observation, reward, latent, latent.clone(),
                            data.get("task_id")[source], data.get("step_count")[source])
    return _authors_rollouts(data, learner, noise_std=noise_std, rollout_steps=rollout_steps, gen=gen)


def _authors_rollouts(data: TensorDictBase, learner: EmbeddingLearner, *, noise_std: float, rollout_steps: int,
                      gen: torch.Generator) -> TensorDict:
    source = (~data.get(("next", "done")).reshape(-1)).nonzero().reshape(-1)  # no rollout from an episode's end
    start, end = transition_episode_bounds(data)
    index, mask = window_index(source, start, end, torch.arange(-learner.n, 0))  # tau_t's past n steps
    observation = data.get("observation")[source]
    window = RollingWindowContext.resume(
        learner.task_encoder, observation=data.get("observation")[index], action=data.get("action")[index],
        reward=data.get(("next", "reward"))[index], mask=mask, current_observation=observation)
    latent = window.current()  # the data's z_t
    task_id, step_count = data.get("task_id")[source], data.get("step_count")[source]
    parts = []
    for k in range(rollout_steps):
        skill = latent + noise_std * torch.randn(latent.shape, generator=gen)
        action = learner.skill_decoder(observation, skill).clamp(-1.0, 1.0)
        next_observation, reward = learner.task_decoder(observation, action, latent)
        window.observe(action, reward, next_observation)
        next_latent = window.current()
        parts.append(_transitions(observation, action, next_observation, reward, latent, next_latent, task_id,
                                  step_count + k))
        observation, latent = next_observation, next_latent
    return torch.cat(parts)


def _transitions(observation: torch.Tensor, action: torch.Tensor, next_observation: torch.Tensor,
                 reward: torch.Tensor, latent: torch.Tensor, next_latent: torch.Tensor, task_id: torch.Tensor,
                 step_count: torch.Tensor) -> TensorDict:
    n = observation.shape[0]
    never = torch.zeros(n, 1, dtype=torch.bool)
    return TensorDict({
        "observation": observation, "action": action, TASK_CONTEXT: latent, "task_id": task_id,
        "episode": torch.full((n,), -1), "step_count": step_count, "behavior_id": torch.full((n,), -1),
        IMAGINED: torch.ones(n, 1, dtype=torch.bool),
        "next": {"observation": next_observation, "reward": reward, "env_reward": torch.zeros(n, 1),
                 "done": never, "terminated": never.clone(), "truncated": never.clone(), "success": never.clone(),
                 TASK_CONTEXT: next_latent},
    }, batch_size=[n])


def with_imagined(data: TensorDictBase, imagined: TensorDict) -> TensorDict:
    """Real ``data`` (flagged ``imagined=False``) followed by ``imagined``, on their shared keys."""
    keys = [k for k in imagined.keys(include_nested=True, leaves_only=True) if k != IMAGINED]
    real = data.select(*keys).to_tensordict()
    real.set(IMAGINED, torch.zeros(real.batch_size[0], 1, dtype=torch.bool))
    return torch.cat([real, imagined.select(*keys, IMAGINED)])
