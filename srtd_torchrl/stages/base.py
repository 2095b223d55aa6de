"""A method's stages: the steps between loading the mix and building the agent.

``conf/method/<name>.yaml`` holds the ``agent`` and, under ``stages``, a ``_target_``ed config
per stage (composed from ``conf/stage/``), run in the order they are listed. Each stage gets the
:class:`StageContext` and its own folder in the run (``<run>/<stage key>/``). A stage that trains
or fits writes one artifact there, with the arguments that rebuild it, and a rerun of a killed run
reads it back instead of redoing the work.

A stage runs in one of two phases. Stages with ``after_conditioning = False`` (the default) shape
the task representation and the data it is learnt from: the quality estimate, the embedding
pre-training, CDS's task rewards. The pipeline then writes every transition's ``task_context``.
Stages with ``after_conditioning = True`` read that context, as SRTD+ID's imaginary demonstrations
do, which carry the ``z`` they were imagined from.

Example:
    >>> class CountTransitions(Stage):
    ...     def run(self, context, folder):
    ...         context.report["transitions_seen"] = context.data.batch_size[0]
    >>> CountTransitions().needs, CountTransitions().after_conditioning
    (frozenset(), False)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase

from srtd_torchrl.conditioning import Conditioning
from srtd_torchrl.data import MixData
from srtd_torchrl.stages.cache import StageCache


@dataclass
class StageContext:
    """What the stages share: the mix, the agent's training data, the run's settings and what stages made.

    Attributes:
        mix: the loaded mix; ``mix.data`` holds its real transitions.
        data: the agent's training data (``mix.data`` plus what stages add, such as imagined transitions).
        seed: the run's seed.
        device: where stages train their networks.
        scale: the run's ``scale`` config: the budgets of the stages' trainings (``scale.embedding``).
        env: the run's ``env`` config (suite settings, for stages that replay episodes).
        progress: show progress bars.
        log: write the stages' training logs (csv) into their folders.
        cache: where finished stages are shared between runs (``stage_cache``), or ``None``.
        embedding: the trained task embedding, once the embedding stage has run.
        report: what the stages add to ``results.json``, key by key.
    """

    mix: MixData
    data: TensorDictBase
    seed: int
    device: torch.device
    scale: DictConfig
    env: DictConfig
    progress: bool = True
    log: bool = True
    cache: StageCache | None = None
    embedding: Conditioning | None = None
    report: dict[str, Any] = field(default_factory=dict)


class Stage(ABC):
    """One step of a method's pipeline. Subclasses set what they ``provide`` and ``need`` (names such as
    ``"quality"`` and ``"embedding"``), the ``conditionings`` they work with (``None``: any), and their phase."""

    provides: frozenset[str] = frozenset()
    needs: frozenset[str] = frozenset()
    conditionings: tuple[str, ...] | None = None
    after_conditioning: bool = False

    @abstractmethod
    def run(self, context: StageContext, folder: Path) -> None:
        """Do the stage's work on ``context`` (in place), keeping its artifacts in ``folder``."""
