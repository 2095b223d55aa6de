"""srtd-train end to end on tiny synthetic data: results, bad configs, reproducibility."""

import json

import pytest
from hydra.errors import MissingConfigException

from srtd_torchrl.errors import MixError, SrtdError
from srtd_torchrl.train import prepare, run_training
from tests.train_fixtures import synthetic_mt10_store, train_cfg


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


@pytest.mark.parametrize("method", ["td3bc", "cql"])
def test_smoke_training_writes_complete_results(store, tmp_path, method):
    results = run_training(train_cfg(store.root, f"method={method}", "method.loss.num_random=2" if method == "cql" else "seed=0"),
                           tmp_path, progress=False)
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["method"] == method and on_disk["updates"] == 30 and on_disk["suite"] == "mt10"
    assert set(on_disk["per_task"]) == set(on_disk["mix"]["assignment"]) and len(on_disk["per_task"]) == 10
    for key in ("mean_success_last", "mean_success_any", "wall_time_s", "package_versions", "config", "seed", "scale"):
        assert key in on_disk
    assert all(v == v and abs(v) < 1e6 for v in on_disk["last_losses"].values())  # finite
    assert [e["updates"] for e in on_disk["evaluations"]] == [20]
    assert results["mix"]["label"] == "MR 5, RP 3, ME 2"
    assert (tmp_path / "logs" / "scalars" / "loss_qvalue.csv").exists()


def test_critic_loss_falls_over_training(store, tmp_path):
    run_training(train_cfg(store.root, "scale.train.updates.default=300", "scale.train.log_every=10",
                           "scale.train.eval_every=0", "method.lr=1e-3"), tmp_path, progress=False)
    rows = [float(r.split(",")[1]) for r in (tmp_path / "logs/scalars/loss_qvalue.csv").read_text().splitlines()]
    assert sum(rows[-5:]) < sum(rows[:5])


def test_same_seed_same_first_losses(store):
    def first_losses(seed):
        setup = prepare(train_cfg(store.root, f"seed={seed}"))
        return [float(setup.method.update(setup.buffer.sample())["loss_qvalue"]) for _ in range(3)]

    assert first_losses(3) == first_losses(3) != first_losses(4)


def test_bad_configs_fail_before_training(store, tmp_path):
    with pytest.raises(MissingConfigException, match="method/sac"):
        train_cfg(store.root, "method=sac")
    with pytest.raises(MixError, match="datasets: 7 dataset.s. missing"):
        prepare(train_cfg(store.root, "dataset=rp10"))
    with pytest.raises(MixError, match="batch_size: got 100000"):
        prepare(train_cfg(store.root, "scale.train.batch_size=100000"))
    with pytest.raises(SrtdError, match="max_episode_steps"):
        prepare(train_cfg(store.root, "env.max_episode_steps=50"))
    assert not list(tmp_path.iterdir())


def test_a_custom_loss_target_from_the_command_line(store, tmp_path):
    results = run_training(train_cfg(store.root, "method.loss._target_=tests.methods.custom_loss.BCWeightedTD3",
                                     "+method.loss.bc_weight=0.5"), tmp_path, progress=False)
    assert results["config"]["method"]["loss"]["_target_"].endswith("BCWeightedTD3")
