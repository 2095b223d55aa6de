"""The embedding stage's artifacts: stage.json rebuilds the learner, and the HCA fit resumes from its file."""

import json

import pytest
import torch

import srtd_torchrl.embedding.stage as stage_module
from srtd_torchrl.data.mix_data import QUALITY_KEY
from srtd_torchrl.embedding.stage import HCA_FILE, load_embedding_learner
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.train import prepare, run_training
from srtd_torchrl.trainers import load_checkpoint, save_checkpoint
from tests.train_fixtures import synthetic_mt10_store, train_cfg

NETS = ["method.embedding.skill_hidden=[16]", "method.embedding.task_hidden=[16]", "method.hca.hidden=[16]"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


def test_a_rerun_reads_the_hca_fit_back_instead_of_fitting_again(store, tmp_path, monkeypatch):
    cfg = train_cfg(store.root, "method=srtd_hca", *NETS)
    first = prepare(cfg, tmp_path)
    artifact = tmp_path / "embedding" / HCA_FILE
    saved = load_checkpoint(artifact, required=("arguments", "quality"))
    assert saved["arguments"]["steps"] == cfg.method.hca.steps and saved["arguments"]["transitions"] == 400
    monkeypatch.setattr(stage_module, "hindsight_quality", lambda *a, **k: pytest.fail("fitted again"))
    again = prepare(cfg, tmp_path)
    torch.testing.assert_close(again.mix.data[QUALITY_KEY], first.mix.data[QUALITY_KEY])


def test_an_hca_file_of_other_arguments_is_refused_with_its_path(store, tmp_path):
    cfg = train_cfg(store.root, "method=srtd_hca", *NETS)
    prepare(cfg, tmp_path)
    save_checkpoint(tmp_path / "embedding" / HCA_FILE, {"arguments": {"steps": 1}, "quality": torch.zeros(400, 1)})
    with pytest.raises(SrtdError, match=f"{HCA_FILE}: arguments: {{'steps': 1}}, but this run's are"):
        prepare(cfg, tmp_path)


def test_stage_json_rebuilds_the_trained_learner(store, tmp_path):
    run_training(train_cfg(store.root, "method=srtd", *NETS[:2]), tmp_path, progress=False)
    recorded = json.loads((tmp_path / "embedding" / "stage.json").read_text())
    assert recorded["learner"]["n"] == 4 and recorded["epochs"] == 1 and recorded["updates"] > 0
    learner = load_embedding_learner(tmp_path / "embedding")
    trained = load_checkpoint(tmp_path / "embedding" / "checkpoint.pt")["method"]
    for name, value in learner.state_dict().items():
        assert torch.equal(value, trained[name]), name
    with pytest.raises(SrtdError, match="stage.json: missing"):
        load_embedding_learner(tmp_path)
