import dataclasses

import pytest
import torch

from srtd_torchrl.data.samplers import episode_bounds, window_index
from srtd_torchrl.embedding.imagination_quality import (
    ImaginationQuality,
    ImaginationQualityWarning,
    imagination_quality,
    warn_of_poor_imagination,
)
from srtd_torchrl.modules import TASK_CONTEXT
from tests.embedding.annotated_data import annotated_data


@pytest.fixture
def annotated():
    return annotated_data(task_ids=(0, 4), length=12)


def test_baselines_are_each_tasks_mean_and_the_unchanged_observation(annotated):
    data, learner = annotated
    quality = imagination_quality(data, learner)
    assert quality.transitions == 72
    action, reward, task = data["action"], data["next", "reward"], data["task_id"]
    own_mean = torch.stack([action[task == t].mean(0) for t in (0, 4)])[(task == 4).long()]
    assert quality.action_mse_task_mean == pytest.approx(float((action - own_mean).pow(2).mean()), rel=1e-5)
    own_reward = torch.stack([reward[task == t].mean(0) for t in (0, 4)])[(task == 4).long()]
    assert quality.reward_mse_task_mean == pytest.approx(float((reward - own_reward).pow(2).mean()), rel=1e-5)
    unchanged = float((data["observation"] - data["next", "observation"]).pow(2).mean())
    assert quality.next_observation_mse_unchanged == pytest.approx(unchanged, rel=1e-5)


def test_a_task_embedding_equal_to_the_own_skill_imagines_the_own_skills_actions(annotated):
    data, learner = annotated
    start, end = episode_bounds(data["episode"])
    window, mask = window_index(torch.arange(72), start, end, torch.arange(-2, 2))
    with torch.no_grad():
        data.set(TASK_CONTEXT, learner.skill_encoder(data["observation"][window], data["action"][window], mask))
    quality = imagination_quality(data, learner)
    assert quality.action_mse == pytest.approx(quality.action_mse_own_skill, rel=1e-6)
    assert quality.skill_gap == 0.0 < quality.skill_gap_shuffled


def test_untrained_decoders_are_named_and_warned_of(annotated):
    data, learner = annotated
    quality = imagination_quality(data, learner)
    problems = quality.problems()
    assert any("imagined actions" in p and "the skill decoder is undertrained" in p for p in problems)
    assert any("next observations" in p for p in problems) and any("imagined rewards" in p for p in problems)
    with pytest.warns(ImaginationQualityWarning, match=r"epochs=3 \(the paper: 300\) with method.stages.embedding.sr_weight=0.01$"):
        warn_of_poor_imagination(quality, embedding_epochs=3, sr_weight=0.01)


def test_decoders_better_than_their_baselines_raise_nothing():
    good = ImaginationQuality(action_mse=0.1, action_mse_own_skill=0.1, action_mse_task_mean=0.5,
                              next_observation_mse=1e-5, next_observation_mse_unchanged=1e-4,
                              reward_mse=1e-3, reward_mse_task_mean=2e-3, skill_gap=0.5, skill_gap_shuffled=8.0,
                              transitions=10)
    assert good.problems() == []
    unaligned = dataclasses.replace(good, action_mse=0.7)
    assert len(unaligned.problems()) == 1 and "0.1: z is not aligned with b" in unaligned.problems()[0]
    poor_reward = dataclasses.replace(good, reward_mse=3e-3)
    assert len(poor_reward.problems()) == 1 and "imagined rewards" in poor_reward.problems()[0]
    assert set(good.as_dict()) == {f.name for f in dataclasses.fields(ImaginationQuality)}


def test_the_sample_is_seeded_and_capped(annotated):
    data, learner = annotated
    a = imagination_quality(data, learner, transitions=30, seed=1)
    assert a == imagination_quality(data, learner, transitions=30, seed=1) and a.transitions == 30
    assert a != imagination_quality(data, learner, transitions=30, seed=2)
