"""Run the embedding stage of an embedding method: quality estimate, pre-training, conditioning.

Pre-training is resumable like any training run: it checkpoints into its own folder
(``<run>/embedding/``), so a rerun of a killed SRTD run skips a finished embedding stage and
goes on with the agent. Beside ``checkpoint.pt`` the folder holds ``stage.json``: the
arguments that rebuild the learner (:func:`load_embedding_learner`) and the stage's budget.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.record.loggers import get_logger

from srtd_torchrl.atomic import write_json_atomic
from srtd_torchrl.data import MixData, make_mix_buffer
from srtd_torchrl.data.mix_data import QUALITY_KEY
from srtd_torchrl.embedding.conditioning import EmbeddingConditioning
from srtd_torchrl.embedding.hca import hindsight_quality
from srtd_torchrl.embedding.learner import EmbeddingLearner
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.trainers import OfflineTrainer, load_checkpoint, save_checkpoint
from srtd_torchrl.trainers.offline import CHECKPOINT

QUALITY_ESTIMATES = ("episode_return", "hca")
STAGE_FILE = "stage.json"
HCA_FILE = "hca_quality.pt"


@dataclass
class EmbeddingStage:
    """What the embedding stage gives the run: the agent's conditioning and a summary for ``results.json``
    (epochs, batch size, updates, wall time and every logged loss)."""

    conditioning: EmbeddingConditioning
    summary: dict[str, Any]


def estimate_quality(cfg: DictConfig, mix: MixData, folder: Path) -> None:
    """Overwrite ``mix.data["quality"]`` as ``method.quality`` says (episode return is already there).

    The HCA fit is a resumable step of its own: its qualities go to ``folder/hca_quality.pt`` with
    the arguments that produced them, and a rerun reads them back instead of fitting again.
    """
    quality = cfg.method.quality
    if quality.estimate not in QUALITY_ESTIMATES:
        raise SrtdError("conf/method", "quality.estimate", f"got {quality.estimate!r}, expected {QUALITY_ESTIMATES}")
    if quality.estimate == "hca":
        mix.data.set(QUALITY_KEY, _hca_quality(cfg, mix, folder / HCA_FILE))
    if quality.normalize:  # per dataset (= per task in a mix): divide by the largest |R|
        values, task_id = mix.data.get(QUALITY_KEY), mix.data.get("task_id")
        for task in task_id.unique():
            rows = task_id == task
            values[rows] = values[rows] / values[rows].abs().max().clamp_min(1e-8)
        mix.data.set(QUALITY_KEY, values)


def _hca_quality(cfg: DictConfig, mix: MixData, artifact: Path) -> torch.Tensor:
    hca = cfg.method.hca
    arguments = {"num_tasks": mix.suite.num_tasks, "gamma": float(cfg.method.quality.gamma),
                 "hidden": list(hca.hidden), "steps": int(hca.steps), "batch_size": int(hca.batch_size),
                 "lr": float(hca.lr), "seed": int(cfg.seed), "transitions": int(mix.data.batch_size[0])}
    if artifact.exists():
        payload = load_checkpoint(artifact, required=("arguments", "quality"))
        if payload["arguments"] != arguments:
            raise SrtdError(artifact, "arguments", f"{payload['arguments']}, but this run's are {arguments}; "
                            "delete the file to fit again")
        return payload["quality"]
    fit = {k: v for k, v in arguments.items() if k != "transitions"}  # recorded only to catch another mix
    fitted = hindsight_quality(mix.data, **fit | {"hidden": tuple(fit["hidden"])})
    save_checkpoint(artifact, {"arguments": arguments, "quality": fitted})
    return fitted


def run_embedding_stage(cfg: DictConfig, mix: MixData, folder: Path, *, progress: bool = True,
                        device: torch.device | str = "cpu") -> EmbeddingStage:
    """Pre-train (or reload) the embeddings of ``cfg.method`` on ``mix``; returns the agent's conditioning.

    Pre-training runs on ``device``; the trained learner comes back on the CPU, where the data it
    annotates and the evaluation context it encodes live.
    """
    estimate_quality(cfg, mix, folder)
    arguments = {"observation_dim": mix.observation_dim, "action_dim": mix.action_dim, "n": int(cfg.method.n),
                 **OmegaConf.to_container(cfg.method.embedding, resolve=True)}
    with torch.random.fork_rng():
        torch.manual_seed(int(cfg.seed))
        learner = EmbeddingLearner(**arguments).to(device)
    stage = cfg.scale.embedding
    buffer = make_mix_buffer(mix, batch_size=int(stage.batch_size), sampling="window", past=int(cfg.method.n),
                             future=int(cfg.method.n), seed=int(cfg.seed))
    updates = int(stage.epochs) * math.ceil(mix.data.batch_size[0] / int(stage.batch_size))
    folder.mkdir(parents=True, exist_ok=True)
    budget = {"epochs": int(stage.epochs), "batch_size": int(stage.batch_size), "updates": updates}
    write_json_atomic(folder / STAGE_FILE, {"learner": arguments, **budget})
    logger = get_logger("csv", logger_name=str(folder), experiment_name="logs") if cfg.logger.backend else None
    outcome = OfflineTrainer(method=learner, buffer=buffer, total_updates=updates, run_dir=folder, logger=logger,
                             checkpoint_every=int(stage.checkpoint_every), log_every=int(stage.log_every),
                             progress=progress, description="embedding", device=device).train()
    summary = {**budget, "train_wall_time_s": outcome.wall_time_s, "loss_history": outcome.loss_history}
    return EmbeddingStage(EmbeddingConditioning(learner.cpu()), summary)


def load_embedding_learner(folder: Path) -> EmbeddingLearner:
    """The trained learner of a finished embedding stage, rebuilt from its ``stage.json`` and ``checkpoint.pt``."""
    stage_file = Path(folder) / STAGE_FILE
    if not stage_file.is_file():
        raise SrtdError(stage_file, None, "missing (not an embedding stage's folder, or one written before "
                        "stage.json existed)")
    learner = EmbeddingLearner(**json.loads(stage_file.read_text())["learner"])
    learner.load_state_dict(load_checkpoint(Path(folder) / CHECKPOINT)["method"])
    return learner
