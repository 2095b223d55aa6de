"""Each embedding loss is finite on real windows and moves only the networks it should."""

import pytest
import torch

from srtd_torchrl.data import DatasetStore, load_mix, make_mix_buffer
from srtd_torchrl.data.named_mixes import named_mix
from srtd_torchrl.embedding import EmbeddingLearner
from tests.train_fixtures import synthetic_mt10_store

N = 2


@pytest.fixture(scope="module")
def windows(tmp_path_factory):
    store: DatasetStore = synthetic_mt10_store(tmp_path_factory.mktemp("store"))
    mix = load_mix(store, named_mix("mr5_rp3_me2"))
    return make_mix_buffer(mix, batch_size=64, sampling="window", past=N, future=N, seed=0).sample()


def learner(sr_weight=0.01):
    torch.manual_seed(0)
    return EmbeddingLearner(observation_dim=39, action_dim=4, n=N, skill_hidden=(32,), task_hidden=(32,),
                            sr_weight=sr_weight)


def grads(module):
    return [p.grad for p in module.parameters()]


def moved(module):
    return any(g is not None and g.abs().sum() > 0 for g in grads(module))


@pytest.mark.parametrize(
    "term, moves, stays",
    [("loss_skill_regularization", ["task_encoder"], ["skill_encoder", "skill_decoder", "task_decoder"]),
     ("loss_skill_reconstruction", ["skill_encoder", "skill_decoder"], ["task_encoder", "task_decoder"]),
     ("loss_skill_prior", ["skill_encoder"], ["skill_decoder", "task_encoder", "task_decoder"]),
     ("loss_task_reconstruction", ["task_encoder", "task_decoder"], ["skill_encoder", "skill_decoder"]),
     ("loss_task_prior", ["task_encoder"], ["task_decoder", "skill_encoder", "skill_decoder"])],
)
def test_each_term_reaches_only_its_networks(windows, term, moves, stays):
    model = learner()
    out = model.loss_module(windows)
    out.get(term).backward()
    for name in moves:
        assert moved(getattr(model, name)), name
    for name in stays:
        assert not moved(getattr(model, name)), name


def test_every_loss_is_finite_and_te_has_no_skill_terms(windows):
    srtd = learner().loss_module(windows)
    te = learner(sr_weight=0.0).loss_module(windows)
    assert all(torch.isfinite(v) for v in srtd.values())
    assert set(te.keys()) == {"loss_task_reconstruction", "loss_task_prior", "mmd_task"}


def test_regularization_is_weighted_by_clipped_quality(windows):
    model = learner()
    low = windows.clone()
    low["quality"] = -torch.ones_like(low["quality"])
    assert float(model.loss_module(low)["loss_skill_regularization"]) == 0.0
    assert float(model.loss_module(windows)["loss_skill_regularization"]) > 0.0


def test_set_keys_renames_the_window_keys(windows):
    model = learner(sr_weight=0.0)
    renamed = windows.clone()
    renamed.rename_key_("observation", "obs")
    model.loss_module.set_keys(observation="obs")
    assert "obs" in model.loss_module.in_keys
    assert torch.isfinite(model.loss_module(renamed)["loss_task_reconstruction"])


def test_reconstruction_falls_with_training(windows):
    model = learner()
    first = [float(model.update(windows)["loss_task_reconstruction"]) for _ in range(60)]
    assert first[-1] < first[0]


def test_losses_and_gradients_equal_those_of_the_whole_matrix_mmd(windows, monkeypatch):
    import sys

    from tests.objectives.test_mmd import reference_mmd

    def losses_and_grads(model):
        model.zero_grad()
        torch.manual_seed(1)  # the same prior samples for both
        out = model.loss_module(windows)
        sum(out.get(k) for k in out.keys() if k.startswith("loss_")).backward()
        return out, [p.grad.clone() for p in model.parameters() if p.grad is not None]

    model = learner()
    blocked, blocked_grads = losses_and_grads(model)
    monkeypatch.setattr(sys.modules["srtd_torchrl.objectives.embedding"], "mmd", reference_mmd)
    whole, whole_grads = losses_and_grads(model)
    assert sorted(blocked.keys()) == sorted(whole.keys())
    for key in whole.keys():
        torch.testing.assert_close(blocked.get(key), whole.get(key), rtol=1e-5, atol=1e-6)
    assert len(blocked_grads) == len(whole_grads)
    for got, expected in zip(blocked_grads, whole_grads, strict=True):
        torch.testing.assert_close(got, expected, rtol=1e-4, atol=1e-6)
