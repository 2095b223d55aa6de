"""SRTD's and TE's embedding stage: pre-train the skill and task embeddings, then say what ``z`` carries.

Pre-training is resumable like any training run: it checkpoints into the stage's folder
(``<run>/embedding/``), so a rerun of a killed SRTD run skips a finished embedding stage and goes
on with the agent. Beside ``checkpoint.pt`` the folder holds ``stage.json``: the arguments that
rebuild the learner (:func:`load_embedding_learner`) and the stage's budget (``scale.embedding``:
epochs and batch size). With a stage cache (``stage_cache``, :mod:`srtd_torchrl.stages.cache`), a
run whose embedding another run has already trained on the same data with the same settings
copies that run's ``checkpoint.pt`` instead of training. The stage adds two entries to
``results.json``: ``embedding_stage`` (the budget, the wall time, every logged loss and, with a
cache, the entry's key and whether it was reused) and ``embedding_diagnostics``
(:func:`~srtd_torchrl.embedding.diagnostics.embedding_diagnostics` of ``z`` on the mix).

Example:
    >>> sorted(EmbeddingStage(n=4).provides), sorted(EmbeddingStage(n=4).needs)
    (['embedding', 'skills'], ['quality'])
    >>> sorted(EmbeddingStage(n=4, sr_weight=0.0).provides)  # TE: no skill networks
    ['embedding']
"""

from __future__ import annotations

import contextlib
import inspect
import json
import math
from pathlib import Path
from typing import Any

import torch
from torchrl.record.loggers import get_logger

from srtd_torchrl.atomic import write_json_atomic
from srtd_torchrl.data import make_mix_buffer
from srtd_torchrl.data.mix_data import QUALITY_KEY
from srtd_torchrl.device import check_network_precision
from srtd_torchrl.embedding.conditioning import EmbeddingConditioning
from srtd_torchrl.embedding.diagnostics import embedding_diagnostics
from srtd_torchrl.embedding.learner import EmbeddingLearner
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.settings import PositiveInt, checked
from srtd_torchrl.stages.base import Stage, StageContext
from srtd_torchrl.stages.cache import tensor_digest
from srtd_torchrl.trainers import OfflineTrainer, load_checkpoint
from srtd_torchrl.trainers.offline import CHECKPOINT

STAGE_FILE = "stage.json"


@checked(forwards_to=[EmbeddingLearner])
class EmbeddingStage(Stage):
    """Pre-train an :class:`~srtd_torchrl.embedding.EmbeddingLearner` on the mix's windows of ``2n`` steps.

    Keyword Args:
        n: the sub-trajectory length (appendix Table 3: 4).
        **learner: the learner's other settings (``latent_dim``, ``sr_weight``, ...; see
            :class:`~srtd_torchrl.embedding.EmbeddingLearner`).
    """

    provides = frozenset({"embedding"})
    needs = frozenset({"quality"})

    def __init__(self, *, n: PositiveInt = 4, **learner: Any) -> None:
        bound = inspect.signature(EmbeddingLearner).bind(observation_dim=1, action_dim=1, n=n, **learner)  # known keys
        self.n, self.learner = int(n), learner
        bound.apply_defaults()
        if bound.arguments["sr_weight"] > 0:  # SRTD's skill networks; TE (sr_weight 0) has none
            self.provides = self.provides | {"skills"}

    def run(self, context: StageContext, folder: Path) -> None:
        mix, budget = context.mix, context.scale.embedding
        arguments = {"observation_dim": mix.observation_dim, "action_dim": mix.action_dim, "n": self.n,
                     **self.learner}
        check_network_precision(str(arguments.get("precision", "fp32")), device=context.device,
                                where="conf/stage/embedding.yaml", key="method.stages.embedding.precision")
        with torch.random.fork_rng():
            torch.manual_seed(context.seed)
            learner = EmbeddingLearner(**arguments).to(context.device)
        batch_size = int(budget.batch_size)
        buffer = make_mix_buffer(mix, batch_size=batch_size, sampling="window", past=self.n, future=self.n,
                                 seed=context.seed)
        updates = int(budget.epochs) * math.ceil(mix.data.batch_size[0] / batch_size)
        summary: dict[str, Any] = {"epochs": int(budget.epochs), "batch_size": batch_size, "updates": updates}
        cache, key, parts, claim = context.cache, None, None, contextlib.nullcontext()
        if cache is not None:  # the key hashes the data's quality: only worth it with a cache
            parts = {"learner": arguments, **summary, "seed": context.seed, "device": context.device.type,
                     "datasets": [[d.metadata.task, d.metadata.quality, d.metadata.checksum] for d in mix.datasets],
                     "quality": tensor_digest(mix.data.get(QUALITY_KEY))}
            key = cache.key("embedding", parts)
            summary["cache_key"], claim = key, cache.claim("embedding", key)
        with claim:  # a run training this entry now: wait for it, then copy its checkpoint
            if cache is not None:
                summary["from_cache"] = not (folder / CHECKPOINT).exists() and cache.fetch("embedding", key, folder)
            folder.mkdir(parents=True, exist_ok=True)
            write_json_atomic(folder / STAGE_FILE, {"learner": arguments, **summary})
            logger = get_logger("csv", logger_name=str(folder), experiment_name="logs") if context.log else None
            outcome = OfflineTrainer(method=learner, buffer=buffer, total_updates=updates, run_dir=folder,
                                     logger=logger, checkpoint_every=int(budget.checkpoint_every),
                                     log_every=int(budget.log_every), progress=context.progress,
                                     description="embedding", device=context.device).train()
            if cache is not None and not summary["from_cache"]:
                cache.store("embedding", key, parts, folder, [CHECKPOINT, STAGE_FILE])
        embedding = EmbeddingConditioning(learner.cpu())
        context.embedding = embedding
        context.report["embedding_stage"] = {**summary, "train_wall_time_s": outcome.wall_time_s,
                                             "loss_history": outcome.loss_history}
        # what z carries of the task, before the agent relies on it
        context.report["embedding_diagnostics"] = embedding_diagnostics(mix.data, z=embedding.contexts(mix.data)[0],
                                                                        seed=context.seed)


def load_embedding_learner(folder: Path) -> EmbeddingLearner:
    """The trained learner of a finished embedding stage, rebuilt from its ``stage.json`` and ``checkpoint.pt``."""
    stage_file = Path(folder) / STAGE_FILE
    if not stage_file.is_file():
        raise SrtdError(stage_file, None, "missing (not an embedding stage's folder, or one written before "
                        "stage.json existed)")
    learner = EmbeddingLearner(**json.loads(stage_file.read_text())["learner"])
    learner.load_state_dict(load_checkpoint(Path(folder) / CHECKPOINT)["method"])
    return learner
