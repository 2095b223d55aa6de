"""The task decoder predicts s' itself (the paper's) or its change from s (``residual=True``)."""

import pytest
import torch

from srtd_torchrl.embedding import EmbeddingLearner
from srtd_torchrl.modules.embeddings import TaskDecoder


def zero_output_decoder(residual: bool) -> TaskDecoder:
    torch.manual_seed(0)
    decoder = TaskDecoder(observation_dim=3, action_dim=2, latent_dim=4, hidden=(8,), residual=residual)
    last = [m for m in decoder.modules() if isinstance(m, torch.nn.Linear)][-1]
    torch.nn.init.zeros_(last.weight)
    torch.nn.init.constant_(last.bias, 0.5)
    return decoder


@pytest.mark.parametrize("residual, offset", [(False, 0.0), (True, 1.0)])
def test_the_residual_decoder_adds_its_output_to_the_observation(residual, offset):
    observation = torch.randn(5, 3)
    next_observation, reward = zero_output_decoder(residual)(observation, torch.zeros(5, 2), torch.zeros(5, 4))
    torch.testing.assert_close(next_observation, offset * observation + 0.5)
    torch.testing.assert_close(reward, torch.full((5, 1), 0.5))  # the reward is never residual


def test_the_learner_builds_the_decoder_it_is_asked_for():
    sizes = dict(observation_dim=3, action_dim=2, n=2, skill_hidden=(8,), task_hidden=(8,))
    assert not EmbeddingLearner(**sizes).task_decoder.residual  # the paper's decoder by default
    assert EmbeddingLearner(**sizes, residual_task_decoder=True).task_decoder.residual


def test_decoders_run_their_networks_on_every_window_position():
    from srtd_torchrl.modules.embeddings import SkillDecoder

    torch.manual_seed(0)
    obs, act, latent = torch.randn(5, 6, 3), torch.randn(5, 6, 2), torch.randn(5, 6, 4)
    skill = SkillDecoder(observation_dim=3, action_dim=2, latent_dim=4, hidden=(8, 8))
    assert torch.equal(skill(obs, latent), torch.tanh(skill.net(torch.cat([obs, latent], -1))))
    task = TaskDecoder(observation_dim=3, action_dim=2, latent_dim=4, hidden=(8, 8))
    next_obs, reward = task(obs, act, latent)
    out = task.net(torch.cat([obs, act, latent], -1))
    assert torch.equal(next_obs, out[..., :3]) and torch.equal(reward, out[..., 3:])
