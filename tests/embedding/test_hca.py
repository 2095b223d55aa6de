import torch
from tensordict import TensorDict

from srtd_torchrl.embedding.hca import hindsight_quality


def test_hindsight_quality_varies_inside_episodes_and_is_finite():
    g = torch.Generator().manual_seed(0)
    n = 400
    action = torch.rand(n, 2, generator=g) * 2 - 1
    reward = (action[:, :1] > 0).float()  # the return depends on the action taken
    data = TensorDict({"observation": torch.randn(n, 3, generator=g), "action": action,
                       "task_id": torch.zeros(n, dtype=torch.int64), "global_episode": torch.arange(n) // 20,
                       "next": {"reward": reward}}, [n])
    quality = hindsight_quality(data, num_tasks=1, steps=300, hidden=(32,), batch_size=128, seed=0)
    assert quality.shape == (n, 1) and torch.isfinite(quality).all()
    per_episode_spread = torch.stack([quality[data["global_episode"] == e].std() for e in range(n // 20)])
    assert (per_episode_spread > 0).all()
    assert torch.equal(quality, hindsight_quality(data, num_tasks=1, steps=300, hidden=(32,), batch_size=128, seed=0))


def test_an_action_that_the_return_explains_gets_the_returns_sign():
    """Eq. 3: pi_z(a | s, R) > pi(a | s) gives (1 - pi / pi_z) * R the sign of R."""
    n = 512
    high = torch.arange(n) % 2 == 0  # one action brings a high return, the other a low one, from the same states
    action = torch.where(high, 0.8, -0.8).unsqueeze(-1).repeat(1, 2)
    reward = torch.zeros(n, 1)
    reward[:, 0] = torch.where(high, 1.0, 0.2)  # one-step episodes: the return is the reward
    data = TensorDict({"observation": torch.zeros(n, 3), "action": action, "task_id": torch.zeros(n, dtype=torch.int64),
                       "global_episode": torch.arange(n), "next": {"reward": reward}}, [n])
    quality = hindsight_quality(data, num_tasks=1, steps=400, hidden=(32,), batch_size=128, lr=3e-3, seed=0)
    assert (quality[high] > 0).float().mean() > 0.95 and (quality[~high] > 0).float().mean() > 0.95
