"""Damage one file of a stored dataset or of a checkpoint: it is detected and named; nothing else changes."""

import os

import pytest

from srtd_torchrl.data import load_dataset
from srtd_torchrl.errors import DatasetError
from srtd_torchrl.train import run_training
from srtd_torchrl.trainers.checkpoint import CheckpointError
from tests.conftest import write_synthetic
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
