"""Damage one file of a stored dataset or of a checkpoint: it is detected and named; nothing else changes."""

import os

import pytest

from srtd_torchrl.data import load_dataset
from srtd_torchrl.errors import DatasetError
from srtd_torchrl.train import run_training
from srtd_torchrl.trainers.checkpoint import CheckpointError
from tests.conftest import open_bars, write_synthetic
from tests.train_fixtures import synthetic_mt10_store, train_cfg


def flip(path):
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    path.write_bytes(bytes(raw))


DAMAGES = {"flip": flip, "truncate": lambda p: os.truncate(p, p.stat().st_size // 2), "delete": os.remove}


@pytest.mark.parametrize("damage", DAMAGES)
@pytest.mark.parametrize("target", ["data/observation.memmap", "data/next/reward.memmap", "data/meta.json",
                                    "dataset.json"])
def test_a_damaged_dataset_file_is_named_and_the_rest_untouched(store, damage, target):  # noqa: C901
    bad = write_synthetic(store, "reach-v3", "MR")
    good = write_synthetic(store, "push-v3", "MR", seed=3)
    before = {p: p.stat().st_mtime_ns for p in store.root.rglob("*") if p.is_file() and "push-v3" in str(p)}
    DAMAGES[damage](bad.path / target)
    with pytest.raises(DatasetError) as err:
        load_dataset(bad.path)
    named = str(err.value)
    assert str(bad.path) in named and (damage == "flip" and target.endswith("memmap") or
                                       target.split("/")[-1].split(".")[0] in named or "checksum" in named)
    assert load_dataset(good.path).metadata.checksum == good.metadata.checksum
    assert before == {p: p.stat().st_mtime_ns for p in store.root.rglob("*") if p.is_file() and "push-v3" in str(p)}


@pytest.mark.parametrize("damage", DAMAGES)
def test_a_damaged_checkpoint_is_named_and_kept(tmp_path, damage):
    store = synthetic_mt10_store(tmp_path / "store")
    cfg = train_cfg(store.root, "scale.train.updates.default=10", "scale.train.eval_every=0")
    run_training(cfg, tmp_path / "run", progress=False)
    checkpoint = tmp_path / "run" / "checkpoint.pt"
    results = (tmp_path / "run" / "results.json").read_bytes()
    if damage == "delete":
        os.remove(checkpoint)  # a deleted checkpoint means: start over (nothing to resume from)
        assert run_training(cfg, tmp_path / "run", progress=False)["resumed_from"] == 0
        return
    DAMAGES[damage](checkpoint)
    damaged = checkpoint.read_bytes()
    with pytest.raises(CheckpointError, match="checkpoint.pt: unreadable checkpoint"):
        run_training(cfg, tmp_path / "run", progress=False)
    assert checkpoint.read_bytes() == damaged and (tmp_path / "run" / "results.json").read_bytes() == results


@pytest.mark.parametrize("part, damage", [
    ("replay", "flip"),  # pickle would load the flipped bytes silently: the SHA-256 catches them
    ("model", "truncate"),
    pytest.param("model", "flip", marks=pytest.mark.slow),
    pytest.param("replay", "truncate", marks=pytest.mark.slow),
    pytest.param("model", "delete", marks=pytest.mark.slow),
    pytest.param("replay", "delete", marks=pytest.mark.slow),
])
def test_a_damaged_sac_checkpoint_is_named_on_resume(tmp_path, damage, part):
    import json

    from hydra import compose, initialize_config_module

    import data_collection.sac as sac
    from data_collection.collect import run_collection
    from srtd_torchrl.config import CONFIG_MODULE

    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose("collect", overrides=[f"data_root={tmp_path}", "behavior=sac", "tasks=[reach-v3]"])
    original, calls = sac._SacRun.checkpoint, {"n": 0}

    def killed_after_second_checkpoint(self, model):
        original(self, model)
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    sac._SacRun.checkpoint = killed_after_second_checkpoint
    try:
        with pytest.raises(KeyboardInterrupt):
            run_collection(cfg)
    finally:
        sac._SacRun.checkpoint = original
    assert not [bar for bar in open_bars() if bar.desc == "reach-v3 sac"]  # the interrupted bar was closed
    work = tmp_path / ".collect/mt10/reach-v3/sac-seed0"
    target = work / json.loads((work / "state.json").read_text())["checkpoint"][part]
    DAMAGES[damage](target)
    stream = sorted(p.name for p in (work / "stream").iterdir())
    with pytest.raises(DatasetError, match=f"{target.name}: unreadable SAC checkpoint"):
        run_collection(cfg)
    assert sorted(p.name for p in (work / "stream").iterdir()) == stream  # the recorded stream is kept
