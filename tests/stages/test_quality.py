"""The quality stages: the episode return as loading computes it, per-task normalization, and a resumable HCA fit."""

import pytest
import torch

import srtd_torchrl.stages.quality as quality_module
from srtd_torchrl.data.mix_data import QUALITY_KEY
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.stages import HCA_FILE, EpisodeReturnQuality
from srtd_torchrl.stages.quality import normalize_per_task
from srtd_torchrl.train import prepare
from srtd_torchrl.trainers import load_checkpoint, save_checkpoint
from tests.train_fixtures import synthetic_mt10_store, train_cfg

NETS = ["method.stages.embedding.skill_hidden=[16]", "method.stages.embedding.task_hidden=[16]",
        "method.stages.quality.hidden=[16]"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


def test_the_episode_return_stage_gives_what_loading_gives_at_its_discount(store, tmp_path):
    setup = prepare(train_cfg(store.root, "method=td3bc"), tmp_path / "one_hot")  # no quality stage: loading's
    loaded = setup.mix.data[QUALITY_KEY].clone()
    EpisodeReturnQuality(gamma=0.99).run(_context(setup), tmp_path / "quality")
    torch.testing.assert_close(setup.mix.data[QUALITY_KEY], loaded, rtol=0, atol=0)
    EpisodeReturnQuality(gamma=0.5, normalize=True).run(_context(setup), tmp_path / "quality")
    other = setup.mix.data[QUALITY_KEY]
    assert not torch.equal(other, loaded) and other.abs().max() <= 1.0
    assert not (tmp_path / "quality").exists()  # nothing to keep: it is computed again in a blink


def test_normalizing_divides_each_task_by_its_largest_magnitude():
    quality = torch.tensor([[2.0], [-4.0], [1.0], [0.5]])
    task = torch.tensor([0, 0, 1, 1])
    assert normalize_per_task(quality, task).flatten().tolist() == [0.5, -1.0, 1.0, 0.5]
    assert quality[1, 0] == -4.0  # the input is left as it was


def test_a_discount_outside_zero_to_one_is_refused_by_the_config(store, tmp_path):
    with pytest.raises(SrtdError, match=r"^conf/method/srtd.yaml: stages.quality.gamma: got 1.5, expected a number"):
        prepare(train_cfg(store.root, "method=srtd", "method.stages.quality.gamma=1.5"), tmp_path)


def test_a_rerun_reads_the_hca_fit_back_instead_of_fitting_again(store, tmp_path, monkeypatch):
    cfg = train_cfg(store.root, "method=srtd_hca", *NETS)
    first = prepare(cfg, tmp_path)
    artifact = tmp_path / "quality" / HCA_FILE
    saved = load_checkpoint(artifact, required=("arguments", "quality"))
    assert saved["arguments"]["steps"] == cfg.method.stages.quality.steps and saved["arguments"]["transitions"] == 400
    monkeypatch.setattr(quality_module, "hindsight_quality", lambda *a, **k: pytest.fail("fitted again"))
    again = prepare(cfg, tmp_path)
    torch.testing.assert_close(again.mix.data[QUALITY_KEY], first.mix.data[QUALITY_KEY])


def test_an_hca_file_of_other_arguments_is_refused_with_its_path(store, tmp_path):
    cfg = train_cfg(store.root, "method=srtd_hca", *NETS)
    prepare(cfg, tmp_path)
    save_checkpoint(tmp_path / "quality" / HCA_FILE, {"arguments": {"steps": 1}, "quality": torch.zeros(400, 1)})
    with pytest.raises(SrtdError, match=f"{HCA_FILE}: arguments: {{'steps': 1}}, but this run's are"):
        prepare(cfg, tmp_path)


def _context(setup):
    from omegaconf import OmegaConf

    from srtd_torchrl.stages import StageContext

    return StageContext(mix=setup.mix, data=setup.mix.data, seed=0, device=torch.device("cpu"),
                        scale=OmegaConf.create({}), env=OmegaConf.create({}))
