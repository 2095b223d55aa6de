"""The embedding stage: stage.json rebuilds the trained learner, and a setting the learner lacks is refused early."""

import json

import pytest
import torch

from srtd_torchrl.errors import SrtdError
from srtd_torchrl.stages import EmbeddingStage, load_embedding_learner
from srtd_torchrl.train import prepare, run_training
from srtd_torchrl.trainers import load_checkpoint
from tests.train_fixtures import synthetic_mt10_store, train_cfg

NETS = ["method.stages.embedding.skill_hidden=[16]", "method.stages.embedding.task_hidden=[16]"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


def test_stage_json_rebuilds_the_trained_learner(store, tmp_path):
    run_training(train_cfg(store.root, "method=srtd", *NETS), tmp_path, progress=False)
    recorded = json.loads((tmp_path / "embedding" / "stage.json").read_text())
    assert recorded["learner"]["n"] == 4 and recorded["epochs"] == 1 and recorded["updates"] > 0
    learner = load_embedding_learner(tmp_path / "embedding")
    trained = load_checkpoint(tmp_path / "embedding" / "checkpoint.pt")["method"]
    for name, value in learner.state_dict().items():
        assert torch.equal(value, trained[name]), name
    with pytest.raises(SrtdError, match="stage.json: missing"):
        load_embedding_learner(tmp_path)


def test_a_setting_the_learner_does_not_take_is_refused_before_any_work(store, tmp_path):
    with pytest.raises(SrtdError, match=r"^conf/method/srtd.yaml: stages.embedding: .*'latent'"):
        prepare(train_cfg(store.root, "method=srtd", "+method.stages.embedding.latent=3"), tmp_path)
    assert not (tmp_path / "run.json").exists()


def test_the_stage_keeps_the_window_length_and_the_learners_settings_apart():
    stage = EmbeddingStage(n=8, latent_dim=2, sr_weight=0.0)
    assert stage.n == 8 and stage.learner == {"latent_dim": 2, "sr_weight": 0.0}
    with pytest.raises(ValueError, match="n: got 0"):
        EmbeddingStage(n=0)


def test_bfloat16_pre_training_is_recorded_and_warned_of_where_the_cpu_lacks_it(store, tmp_path, monkeypatch):
    from srtd_torchrl import device

    monkeypatch.setattr(device, "has_bf16_products", lambda _: False)
    with pytest.warns(device.ReducedPrecisionWarning, match=r"method.stages.embedding.precision=bf16: this CPU"):
        run_training(train_cfg(store.root, "method=srtd", *NETS, "method.stages.embedding.precision=bf16"),
                     tmp_path, progress=False)
    assert json.loads((tmp_path / "embedding" / "stage.json").read_text())["learner"]["precision"] == "bf16"
    assert load_embedding_learner(tmp_path / "embedding").task_encoder.precision == "bf16"
    with pytest.raises(ValueError, match="precision"):
        EmbeddingStage(precision="fp16")
