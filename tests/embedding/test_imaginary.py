import pytest
import torch

from srtd_torchrl.data import FIELDS
from srtd_torchrl.embedding import IMAGINED, EmbeddingLearner, imaginary_demonstrations
from srtd_torchrl.embedding.imaginary import with_imagined
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.modules import TASK_CONTEXT
from tests.embedding.annotated_data import annotated_data


@pytest.fixture
def annotated():
    return annotated_data(task_ids=(2,), length=10)


def test_imagined_transitions_have_the_format_keys_and_shapes_and_are_flagged(annotated):
    data, learner = annotated
    fake = imaginary_demonstrations(data, learner, amount=0.5, seed=0)
    assert fake.batch_size == (15,)
    for spec in FIELDS:
        assert fake.get(spec.key).dtype == spec.dtype, spec.name
        assert fake.get(spec.key).shape == spec.shape(n=15, observation_dim=39, action_dim=4), spec.name
    assert fake[IMAGINED].all() and (fake["task_id"] == 2).all() and (fake["action"].abs() <= 1).all()
    torch.testing.assert_close(fake[TASK_CONTEXT], fake["next", TASK_CONTEXT])
    joined = with_imagined(data, fake)
    assert joined.batch_size == (45,) and int(joined[IMAGINED].sum()) == 15


def test_authors_mode_rolls_from_every_transition_that_does_not_end_its_episode(annotated):
    data, learner = annotated
    fake = imaginary_demonstrations(data, learner, mode="authors", rollout_steps=4, noise_std=0.1, seed=0)
    starts = ~data["next", "done"].reshape(-1)
    assert int(starts.sum()) == 27 and fake.batch_size == (4 * 27,)  # 3 episodes of 10: their last steps left out
    torch.testing.assert_close(fake["next", "observation"][:27], fake["observation"][27:54])  # a rollout
    torch.testing.assert_close(fake[TASK_CONTEXT][:27], data[TASK_CONTEXT][starts])  # the clean z of the data
    torch.testing.assert_close(fake["next", TASK_CONTEXT][:27], fake[TASK_CONTEXT][27:54])  # z re-encoded on


def test_authors_mode_perturbs_only_the_skill_latent(annotated):
    data, learner = annotated
    fake = imaginary_demonstrations(data, learner, mode="authors", rollout_steps=2, noise_std=0.5, seed=0)
    observation, action, z = fake["observation"], fake["action"], fake[TASK_CONTEXT]
    next_observation, reward = learner.task_decoder(observation, action, z)  # the task decoder read the clean z
    torch.testing.assert_close(fake["next", "observation"], next_observation)
    torch.testing.assert_close(fake["next", "reward"], reward)
    clean = learner.skill_decoder(observation, z).clamp(-1.0, 1.0)
    assert (action - clean).abs().max() > 1e-3  # the actions came from a perturbed skill latent
    exact = imaginary_demonstrations(data, learner, mode="authors", rollout_steps=2, noise_std=0.0, seed=0)
    torch.testing.assert_close(exact["action"], learner.skill_decoder(exact["observation"], exact[TASK_CONTEXT])
                               .clamp(-1.0, 1.0))


def test_imagination_is_seeded_and_needs_skill_networks(annotated):
    data, learner = annotated
    a = imaginary_demonstrations(data, learner, seed=3)
    b = imaginary_demonstrations(data, learner, seed=3)
    assert torch.equal(a["observation"], b["observation"])
    te = EmbeddingLearner(observation_dim=39, action_dim=4, n=2, sr_weight=0.0)
    with pytest.raises(SrtdError, match="needs the skill decoder"):
        imaginary_demonstrations(data, te)
    with pytest.raises(SrtdError, match="imaginary.mode"):
        imaginary_demonstrations(data, learner, mode="dream")
