"""The offline RL loop: sample, update, log, evaluate, checkpoint; resumable to the same end.

Example:
    >>> trainer = OfflineTrainer(method=method, buffer=buffer, total_updates=1000, run_dir=run_dir)  # doctest: +SKIP
    >>> outcome = trainer.train()  # doctest: +SKIP
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import torch
from tensordict import TensorDictBase
from torchrl.data import ReplayBuffer
from torchrl.record.loggers import Logger
from tqdm import tqdm

from srtd_torchrl.errors import SrtdError
from srtd_torchrl.methods.base import Learner
from srtd_torchrl.trainers.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from srtd_torchrl.trainers.csv_logs import trim_csv_scalars

CHECKPOINT = "checkpoint.pt"


class Evaluation(Protocol):
    """What the trainer reads of an evaluation (:class:`~srtd_torchrl.evaluation.EvaluationResult` is one)."""

    @property
    def mean_success_last(self) -> float: ...

    @property
    def mean_success_any(self) -> float: ...

    @property
    def mean_return(self) -> float: ...

    def as_dict(self) -> dict[str, Any]: ...


class NonFiniteLossError(SrtdError):
    """A loss became NaN or infinite: the run stops rather than train on it."""


@dataclass
class TrainingOutcome:
    """What a run did: updates, time, the last logged losses, every logged loss and every evaluation.

    ``wall_time_s`` is the training time of the whole run: a resumed run adds the time its earlier
    sessions spent up to the checkpoint it resumed from (the updates after it are redone and timed again).
    """

    updates: int
    wall_time_s: float
    resumed_from: int
    last_losses: dict[str, float]
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    loss_history: list[dict[str, float]] = field(default_factory=list)  # {"updates": u, loss: value...} per log


class OfflineTrainer:
    """Runs ``method.update`` on batches of ``buffer`` until ``total_updates``.

    Keyword Args:
        method: the learner (an offline method, or the embedding stage).
        buffer: the replay buffer (its generator is checkpointed too).
        total_updates: gradient updates of the whole run.
        run_dir: folder of the checkpoint (and of the logs).
        logger: a TorchRL logger, or None.
        evaluate: ``method -> EvaluationResult``, called every ``eval_every`` updates (0: never).
        eval_every: updates between evaluations.
        checkpoint_every: updates between checkpoints (and at the end).
        log_every: updates between logged (and shown) losses.
        progress: show a progress bar.
        description: the progress bar's label.
        device: where ``method`` lives; each sampled batch is sent there (the buffer stays on the CPU),
            and on a GPU its random state is checkpointed too.
    """

    def __init__(
        self, *, method: Learner, buffer: ReplayBuffer, total_updates: int, run_dir: Path,
        logger: Logger | None = None, evaluate: Callable[[Learner], Evaluation] | None = None,
        eval_every: int = 0, checkpoint_every: int = 10_000, log_every: int = 100, progress: bool = True,
        description: str = "train", device: torch.device | str = "cpu",
    ) -> None:
        self.method, self.buffer, self.total_updates = method, buffer, total_updates
        self.run_dir, self.logger, self.evaluate = Path(run_dir), logger, evaluate
        self.eval_every, self.checkpoint_every, self.log_every = eval_every, checkpoint_every, log_every
        self.progress, self.description = progress, description
        self.device = torch.device(device)
        self.evaluations: list[dict[str, Any]] = []
        self._last_losses: dict[str, float] = {}  # the last logged losses, kept by the checkpoint
        self.loss_history: list[dict[str, float]] = []  # every logged step's losses, kept by the checkpoint
        self._earlier_time_s = 0.0  # training time of the sessions before the checkpoint resumed from
        self._began = 0.0

    @property
    def checkpoint_path(self) -> Path:
        return self.run_dir / CHECKPOINT

    def train(self) -> TrainingOutcome:
        start = self._resume()
        updates = start
        self._began = time.perf_counter()
        with tqdm(total=self.total_updates, initial=start, unit="upd", desc=self.description,
                  disable=not self.progress, dynamic_ncols=True) as bar:
            while updates < self.total_updates:
                losses = self.method.update(self._sample())
                updates += 1
                bar.update(1)
                logged = updates % self.log_every == 0 or updates == self.total_updates
                checkpointed = updates % self.checkpoint_every == 0 or updates == self.total_updates
                if logged or checkpointed:  # a loss read back anyway, or a checkpoint that must not hold a diverged run
                    values = {k: float(v) for k, v in losses.items()}
                    self._stop_if_not_finite(values, updates)
                if logged:
                    self._last_losses = values
                    self.loss_history.append({"updates": updates, **values})
                    self._log(self._last_losses, updates)
                    bar.set_postfix({k.removeprefix("loss_"): f"{v:.3g}" for k, v in self._last_losses.items()})
                if self._evaluation_due(updates):
                    self._evaluate(updates)
                if checkpointed:
                    self._checkpoint(updates)
        return TrainingOutcome(updates, self._train_time_s(), start, dict(self._last_losses), self.evaluations,
                               list(self.loss_history))

    def _stop_if_not_finite(self, losses: dict[str, float], updates: int) -> None:
        bad = {k: v for k, v in losses.items() if not math.isfinite(v)}
        if bad:
            kept = (f"its last checkpoint (update {int(load_checkpoint(self.checkpoint_path)['updates'])}) is kept"
                    if self.checkpoint_path.exists() else "no checkpoint was written")
            raise NonFiniteLossError(self.run_dir, next(iter(bad)), f"{bad} at update {updates}: training stopped and "
                                     f"{kept}; lower the learning rate or check the data for extreme values")

    def _evaluation_due(self, updates: int) -> bool:
        """An evaluation every ``eval_every`` updates; the run's final one is left to the caller."""
        return bool(self.eval_every and self.evaluate and updates % self.eval_every == 0
                    and updates < self.total_updates)

    def _train_time_s(self) -> float:
        return self._earlier_time_s + time.perf_counter() - self._began

    def _sample(self) -> TensorDictBase:
        batch = self.buffer.sample()
        return batch if self.device.type == "cpu" else batch.to(self.device, non_blocking=True)

    def _evaluate(self, updates: int) -> Evaluation:
        result = self.evaluate(self.method)
        self.evaluations.append({"updates": updates, **result.as_dict()})
        self._log({"eval/success_last": result.mean_success_last, "eval/success_any": result.mean_success_any,
                   "eval/return": result.mean_return}, updates)
        return result

    def _log(self, values: dict[str, float], updates: int) -> None:
        if self.logger is not None:
            for name, value in values.items():
                self.logger.log_scalar(name, value, step=updates)

    def _checkpoint(self, updates: int) -> None:
        cuda_rng = torch.cuda.get_rng_state(self.device) if self.device.type == "cuda" else None
        save_checkpoint(self.checkpoint_path, {
            "method": self.method.state_dict(),
            "optimizers": self.method.optimizer_state(),
            "updates": updates,
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": cuda_rng,
            "sampler_rng": self.buffer._rng.get_state(),
            "evaluations": self.evaluations,
            "last_losses": self._last_losses,
            "loss_history": self.loss_history,
            "train_time_s": self._train_time_s(),
        })

    def _resume(self) -> int:
        if not self.checkpoint_path.exists():
            return 0
        payload = load_checkpoint(self.checkpoint_path)
        try:
            self.method.load_state_dict(payload["method"])
            self.method.load_optimizer_state(payload["optimizers"])
        except (RuntimeError, KeyError, ValueError) as err:
            raise CheckpointError(self.checkpoint_path, "method", f"does not fit this run's method ({err})") from None
        torch.set_rng_state(payload["torch_rng"])
        if self.device.type == "cuda" and payload.get("cuda_rng") is not None:
            torch.cuda.set_rng_state(payload["cuda_rng"], self.device)
        self.buffer._rng.set_state(payload["sampler_rng"])
        self.evaluations = list(payload.get("evaluations", []))
        self._last_losses = dict(payload.get("last_losses", {}))  # a run killed after its last update reports them
        self.loss_history = list(payload.get("loss_history", []))  # absent from checkpoints before it was kept
        self._earlier_time_s = float(payload.get("train_time_s", 0.0))  # absent from checkpoints before it was kept
        updates = int(payload["updates"])
        log_dir = getattr(getattr(self.logger, "experiment", None), "log_dir", None)
        if log_dir is not None:
            trim_csv_scalars(Path(log_dir), last_step=updates)
        return updates
