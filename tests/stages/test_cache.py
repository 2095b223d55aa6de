"""The stage cache: a run that would train an embedding another run has trained (or is training) copies it, and only then."""

import json
import os
import subprocess
import sys
import threading

import pytest
import torch

import srtd_torchrl.stages.cache as cache_module
from srtd_torchrl.embedding.learner import EmbeddingLearner
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.stages import StageCache
from srtd_torchrl.train import run_training
from srtd_torchrl.trainers import load_checkpoint
from tests.train_fixtures import synthetic_mt10_store, train_cfg

NETS = ["method=srtd", "method.stages.embedding.skill_hidden=[16]", "method.stages.embedding.task_hidden=[16]"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


@pytest.fixture
def counted_updates(monkeypatch):
    calls = []
    update = EmbeddingLearner._update
    monkeypatch.setattr(EmbeddingLearner, "_update", lambda self, batch: calls.append(1) or update(self, batch))
    return calls


def entries(root):
    return sorted(p.name for p in (root / "embedding").iterdir())


def test_an_agent_ablation_reuses_the_embedding_and_matches_a_run_without_the_cache(store, tmp_path, counted_updates):
    cache = f"stage_cache={tmp_path / 'cache'}"
    first = run_training(train_cfg(store.root, *NETS, cache), tmp_path / "none", progress=False)
    trained = len(counted_updates)
    assert trained == first["embedding_stage"]["updates"] > 0 and not first["embedding_stage"]["from_cache"]
    ablation = ["scale.train.normalize_observations=global"]
    second = run_training(train_cfg(store.root, *NETS, *ablation, cache), tmp_path / "global", progress=False)
    assert len(counted_updates) == trained and second["embedding_stage"]["from_cache"]  # nothing trained again
    assert second["embedding_stage"]["cache_key"] == first["embedding_stage"]["cache_key"]
    alone = run_training(train_cfg(store.root, *NETS, *ablation), tmp_path / "alone", progress=False)
    assert second["last_losses"] == alone["last_losses"] and second["per_task"] == alone["per_task"]
    assert second["embedding_diagnostics"] == alone["embedding_diagnostics"] == first["embedding_diagnostics"]
    copied = load_checkpoint(tmp_path / "global" / "embedding" / "checkpoint.pt")["method"]
    for name, value in load_checkpoint(tmp_path / "alone" / "embedding" / "checkpoint.pt")["method"].items():
        assert torch.equal(value, copied[name]), name
    assert len(entries(tmp_path / "cache")) == 1


@pytest.mark.parametrize("change", ["seed=1", "method.stages.embedding.sr_weight=0.5",
                                    "method.stages.quality.gamma=0.9", "scale.embedding.epochs=2"])
def test_a_setting_the_embedding_depends_on_makes_a_new_entry(store, tmp_path, change):
    cache = f"stage_cache={tmp_path / 'cache'}"
    run_training(train_cfg(store.root, *NETS, cache), tmp_path / "a", progress=False)
    other = run_training(train_cfg(store.root, *NETS, cache, change), tmp_path / "b", progress=False)
    assert not other["embedding_stage"]["from_cache"] and len(entries(tmp_path / "cache")) == 2


def test_another_source_of_the_package_makes_another_key(tmp_path, monkeypatch):
    cache = StageCache(tmp_path)
    before = cache.key("embedding", {"seed": 0})
    monkeypatch.setattr(cache_module, "source_fingerprint", lambda: "edited")  # as imported by the cache
    assert cache.key("embedding", {"seed": 0}) != before


def test_a_damaged_entry_is_refused_with_its_folder(store, tmp_path):
    cache = f"stage_cache={tmp_path / 'cache'}"
    run_training(train_cfg(store.root, *NETS, cache), tmp_path / "a", progress=False)
    (entry,) = (tmp_path / "cache" / "embedding").iterdir()
    blob = bytearray((entry / "checkpoint.pt").read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    (entry / "checkpoint.pt").write_bytes(bytes(blob))
    with pytest.raises(SrtdError, match=f"{entry}: a damaged cache entry .* delete the folder"):
        run_training(train_cfg(store.root, *NETS, cache, "scale.train.normalize_observations=global"), tmp_path / "b",
                     progress=False)
    assert json.loads((entry / "key.json").read_text())["stage"] == "embedding"


def test_a_second_claim_waits_until_the_first_is_released(tmp_path, capfd):
    cache, order = StageCache(tmp_path), []

    def second():
        with cache.claim("embedding", "k"):
            order.append("second")

    with cache.claim("embedding", "k"):
        waiting = threading.Thread(target=second)
        waiting.start()
        waiting.join(0.5)
        assert waiting.is_alive() and order == []
        order.append("first")
    waiting.join(10)
    assert order == ["first", "second"]
    assert "another run is training embedding entry k; waiting for it" in capfd.readouterr().err
    with cache.claim("embedding", "other"):  # claims of other entries do not wait for each other
        with cache.claim("embedding", "k"):
            pass


def test_a_killed_holder_releases_its_claim(tmp_path):
    code = (f"import time; from srtd_torchrl.stages import StageCache; "
            f"StageCache({str(tmp_path)!r}).claim('embedding', 'k').__enter__(); print('held', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    holder.kill()
    holder.wait()
    claimed = threading.Thread(target=lambda: StageCache(tmp_path).claim("embedding", "k").__enter__())
    claimed.start()
    claimed.join(10)
    assert not claimed.is_alive()


def test_a_parallel_sweep_of_the_agent_trains_the_embedding_once(store, tmp_path):
    command = [sys.executable, "-m", "srtd_torchrl.train", "-m", *NETS, "scale.train.normalize_observations=none,global",
               "scale=smoke", "scale.embedding.epochs=40", f"data_root={store.root}", "logger=none", "method.agent.hidden=[32,32]",
               "scale.train.eval_episodes=1", "env.max_episode_steps=10", f"stage_cache={tmp_path / 'cache'}",
               f"hydra.sweep.dir={tmp_path / 'sweep'}", "hydra.sweep.subdir=${hydra.job.num}", "hydra/launcher=local_parallel"]
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    stages = [json.loads(p.read_text())["embedding_stage"] for p in (tmp_path / "sweep").rglob("results.json")]
    assert sorted(s["from_cache"] for s in stages) == [False, True]  # one trained it, the other copied it
    assert len(entries(tmp_path / "cache")) == 1
