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
