"""A training run interrupted mid-way resumes to the same final update count, without duplicated log rows;
batches go to the trainer's device."""

import time

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from srtd_torchrl.data.buffer import memmap_buffer
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.methods.base import Learner, OfflineMethod
from srtd_torchrl.train import prepare, run_training
from srtd_torchrl.trainers import OfflineTrainer
from srtd_torchrl.trainers.checkpoint import CheckpointError
from tests.conftest import open_bars
from tests.train_fixtures import synthetic_mt10_store, train_cfg


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


@pytest.mark.parametrize("method", ["td3bc", "pcgrad"])  # pcgrad: its projection order is checkpointed too
def test_interrupted_run_resumes_to_the_same_end(store, tmp_path, monkeypatch, method):
    cfg = train_cfg(store.root, f"method={method}", "scale.train.updates.default=40",
                    "scale.train.checkpoint_every=10", "scale.train.log_every=1", "scale.train.eval_every=0")
    reference = run_training(cfg, tmp_path / "reference", progress=False)
    original = OfflineMethod.update

    def killed_at_25(self, batch):
        if int(self.num_updates) == 25:
            raise KeyboardInterrupt("killed")
        return original(self, batch)

    monkeypatch.setattr(OfflineMethod, "update", killed_at_25)
    with pytest.raises(KeyboardInterrupt) as killed:  # its traceback keeps an unclosed bar alive
        run_training(cfg, tmp_path / "run", progress=True)
    assert killed.traceback and not [bar for bar in open_bars() if bar.unit == "upd"]
    monkeypatch.setattr(OfflineMethod, "update", original)
    rows = (tmp_path / "run/logs/scalars/loss_qvalue.csv").read_text().splitlines()
    assert len(rows) == 25  # logged past the checkpoint at 20

    resumed = run_training(cfg, tmp_path / "run", progress=False)
    assert resumed["updates"] == 40 and resumed["resumed_from"] == 20
    steps = [int(r.split(",")[0]) for r in (tmp_path / "run/logs/scalars/loss_qvalue.csv").read_text().splitlines()]
    assert steps == list(range(1, 41))  # one row per update, none twice
    # with the RNG and sampler states restored, the resumed run ends where the uninterrupted one does
    assert resumed["last_losses"] == pytest.approx(reference["last_losses"], rel=1e-4)


def test_a_run_killed_after_its_last_update_reports_the_losses_it_ended_with(store, tmp_path):
    cfg = train_cfg(store.root, "scale.train.updates.default=12", "scale.train.checkpoint_every=5",
                    "scale.train.log_every=5", "scale.train.eval_every=0")
    finished = run_training(cfg, tmp_path, progress=False)
    (tmp_path / "results.json").unlink()  # killed between the last checkpoint and the results
    rerun = run_training(cfg, tmp_path, progress=False)
    assert rerun["resumed_from"] == 12 and rerun["last_losses"] == finished["last_losses"] != {}


def test_a_damaged_checkpoint_is_refused_with_its_path(store, tmp_path):
    cfg = train_cfg(store.root, "scale.train.updates.default=10", "scale.train.eval_every=0")
    run_training(cfg, tmp_path, progress=False)
    (tmp_path / "checkpoint.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="checkpoint.pt: unreadable checkpoint"):
        run_training(cfg, tmp_path, progress=False)


def test_a_checkpoint_of_another_method_is_refused(store, tmp_path):
    run_training(train_cfg(store.root, "scale.train.updates.default=10", "scale.train.eval_every=0"), tmp_path,
                 progress=False)
    other = train_cfg(store.root, "scale.train.updates.default=10", "scale.train.eval_every=0", "method.agent.hidden=[16]")
    with pytest.raises(SrtdError, match=r"run.json: this folder holds a run of other settings \(method.agent.hidden: "):
        run_training(other, tmp_path, progress=False)  # srtd-train's run record refuses it first
    setup = prepare(other, tmp_path / "other")
    trainer = OfflineTrainer(method=setup.method, buffer=setup.buffer, total_updates=10, run_dir=tmp_path,
                             progress=False)
    with pytest.raises(CheckpointError, match="method: does not fit"):  # so does the trainer, from Python
        trainer.train()


class DeviceRecorder(Learner):
    """A learner that records the device of every batch it is given."""

    def __init__(self):
        super().__init__()
        self.loss_module = nn.Identity()
        self.devices = []

    def _update(self, batch):
        self.devices.append(batch.device)
        return {"loss": torch.zeros(())}


def test_each_batch_goes_to_the_trainers_device(tmp_path):
    data = TensorDict({"observation": torch.randn(8, 3)}, [8])
    buffer = memmap_buffer(data, batch_size=4, seed=0)
    learner = DeviceRecorder()
    OfflineTrainer(method=learner, buffer=buffer, total_updates=3, run_dir=tmp_path, progress=False,
                   device="meta").train()
    assert learner.devices == [torch.device("meta")] * 3
    assert buffer.sample()["observation"].device == torch.device("cpu")  # the storage stays on the CPU


class ScriptedLearner(Learner):
    """A learner whose loss is its update count and whose every update takes ``delay`` s; raises at ``fail_at``."""

    def __init__(self, fail_at: int | None = None, delay: float = 0.0):
        super().__init__()
        self.loss_module = nn.Identity()
        self.fail_at, self.delay = fail_at, delay

    def _update(self, batch):
        if self.updates_done == self.fail_at:
            raise KeyboardInterrupt("killed")
        time.sleep(self.delay)
        return {"loss": torch.tensor(float(self.updates_done + 1))}


def test_a_resumed_run_counts_the_training_time_of_its_earlier_sessions(tmp_path):
    buffer = memmap_buffer(TensorDict({"observation": torch.randn(8, 3)}, [8]), batch_size=4, seed=0)

    def trainer(learner):
        return OfflineTrainer(method=learner, buffer=buffer, total_updates=30, run_dir=tmp_path, progress=False,
                              checkpoint_every=10)

    with pytest.raises(KeyboardInterrupt):
        trainer(ScriptedLearner(fail_at=25, delay=0.01)).train()  # 25 updates done, checkpoint at 20
    resumed = trainer(ScriptedLearner(delay=0.01)).train()  # updates 21-30
    assert resumed.resumed_from == 20
    assert resumed.wall_time_s >= 0.30  # 20 updates before the checkpoint, 10 after it, 10 ms each
    finished = trainer(ScriptedLearner(delay=0.01)).train()  # nothing left to do: the whole run's time, not this call's
    assert finished.resumed_from == 30 and finished.wall_time_s >= resumed.wall_time_s - 0.05


def test_the_loss_history_survives_a_kill_and_holds_each_logged_step_once(tmp_path):
    buffer = memmap_buffer(TensorDict({"observation": torch.randn(8, 3)}, [8]), batch_size=4, seed=0)

    def trainer(learner):
        return OfflineTrainer(method=learner, buffer=buffer, total_updates=30, run_dir=tmp_path, progress=False,
                              checkpoint_every=10, log_every=5)

    with pytest.raises(KeyboardInterrupt):
        trainer(ScriptedLearner(fail_at=27)).train()  # logged 5..25, checkpoint at 20
    resumed = trainer(ScriptedLearner()).train()
    assert [row["updates"] for row in resumed.loss_history] == [5, 10, 15, 20, 25, 30]
    assert [row["loss"] for row in resumed.loss_history] == [5.0, 10.0, 15.0, 20.0, 25.0, 30.0]


class DivergingLearner(Learner):
    """A learner whose loss turns NaN from update ``nan_from`` on, as a diverging critic's does."""

    def __init__(self, nan_from: int):
        super().__init__()
        self.loss_module = nn.Linear(1, 1)
        self.nan_from = nan_from

    def _update(self, batch):
        value = float("nan") if self.updates_done + 1 >= self.nan_from else 1.0
        return {"loss_qvalue": torch.tensor(value), "loss_actor": torch.tensor(0.5)}


def test_a_run_whose_loss_stops_being_finite_stops_before_its_next_checkpoint(tmp_path):
    from srtd_torchrl.trainers import load_checkpoint
    from srtd_torchrl.trainers.offline import NonFiniteLossError

    buffer = memmap_buffer(TensorDict({"observation": torch.randn(8, 3)}, [8]), batch_size=4, seed=0)
    trainer = OfflineTrainer(method=DivergingLearner(nan_from=15), buffer=buffer, total_updates=50, run_dir=tmp_path,
                             checkpoint_every=10, log_every=100, progress=False)
    with pytest.raises(NonFiniteLossError) as stopped:
        trainer.train()
    assert str(stopped.value) == (f"{tmp_path}: loss_qvalue: {{'loss_qvalue': nan}} at update 20: training stopped and "
                                  "its last checkpoint (update 10) is kept; lower the learning rate or check the data "
                                  "for extreme values")
    assert load_checkpoint(tmp_path / "checkpoint.pt")["updates"] == 10
