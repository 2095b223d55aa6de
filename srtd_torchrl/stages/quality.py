"""The quality ``R(s, a)`` of every transition, which weights SRTD's skill regularizer L_SR.

Two stages give it, under the key ``stages.quality`` (``conf/stage/episode_return.yaml``,
``conf/stage/hindsight_quality.yaml``):

- :class:`EpisodeReturnQuality`: the discounted return of the transition's episode, the same for
  all its transitions (the authors' code);
- :class:`HindsightQuality`: SRTD+HCA's hindsight advantage (appendix C.3), which varies inside an
  episode. Its fit is resumable: the qualities go to ``<run>/quality/hca_quality.pt`` with the
  arguments that produced them, and a rerun reads them back instead of fitting again.

Both can divide each dataset's qualities by their largest magnitude (``normalize``).

Example:
    >>> EpisodeReturnQuality(gamma=0.99).provides
    frozenset({'quality'})
"""

from __future__ import annotations

from abc import abstractmethod
from pathlib import Path

import torch
from tensordict import TensorDictBase

from srtd_torchrl.data.mix_data import QUALITY_KEY
from srtd_torchrl.data.quality import episode_discounted_return
from srtd_torchrl.data.samplers import episode_ids
from srtd_torchrl.embedding.hca import hindsight_quality
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.settings import Fraction, Positive, PositiveInt, Widths, checked
from srtd_torchrl.stages.base import Stage, StageContext
from srtd_torchrl.trainers import load_checkpoint, save_checkpoint

HCA_FILE = "hca_quality.pt"


def normalize_per_task(quality: torch.Tensor, task_id: torch.Tensor) -> torch.Tensor:
    """``quality`` divided by the largest ``|quality|`` of its task (each task is one dataset of a mix)."""
    quality = quality.clone()
    for task in task_id.unique():
        rows = task_id == task
        quality[rows] = quality[rows] / quality[rows].abs().max().clamp_min(1e-8)
    return quality


@checked
class _QualityStage(Stage):
    provides = frozenset({"quality"})

    def __init__(self, *, gamma: Fraction = 0.99, normalize: bool = False) -> None:
        self.gamma, self.normalize = float(gamma), bool(normalize)

    @abstractmethod
    def estimate(self, context: StageContext, folder: Path) -> torch.Tensor:
        """``[N, 1]`` qualities of ``context.mix.data``'s transitions."""

    def run(self, context: StageContext, folder: Path) -> None:
        quality = self.estimate(context, folder)
        if self.normalize:
            quality = normalize_per_task(quality, context.mix.data.get("task_id"))
        context.mix.data.set(QUALITY_KEY, quality)


class EpisodeReturnQuality(_QualityStage):
    """``R(s, a)`` = the discounted return of the transition's episode (``sum_t gamma^t r_t``).

    Keyword Args:
        gamma: the discount (the authors' code: 0.99).
        normalize: divide each dataset's qualities by their largest ``|R|``.
    """

    def estimate(self, context: StageContext, folder: Path) -> torch.Tensor:
        data: TensorDictBase = context.mix.data
        reward = data.get(("next", "reward")).squeeze(-1)
        return episode_discounted_return(reward, episode_ids(data), data.get("step_count"),
                                         gamma=self.gamma).unsqueeze(-1)


@checked
class HindsightQuality(_QualityStage):
    """``R(s, a)`` = the hindsight advantage of SRTD+HCA (:func:`~srtd_torchrl.embedding.hca.hindsight_quality`).

    Keyword Args:
        gamma: the discount of the return-to-go.
        normalize: divide each dataset's qualities by their largest ``|R|``.
        hidden: widths of the behaviour and return-conditioned policies.
        steps: fitting steps of the two policies.
        batch_size: transitions per fitting step.
        lr: their Adam learning rate.
    """

    def __init__(self, *, gamma: Fraction = 0.99, normalize: bool = False, hidden: Widths = (256, 256),
                 steps: PositiveInt = 2000, batch_size: PositiveInt = 256, lr: Positive = 3e-4) -> None:
        super().__init__(gamma=gamma, normalize=normalize)
        self.hidden, self.steps, self.batch_size, self.lr = list(hidden), int(steps), int(batch_size), float(lr)

    def estimate(self, context: StageContext, folder: Path) -> torch.Tensor:
        data, artifact = context.mix.data, folder / HCA_FILE
        arguments = {"num_tasks": context.mix.suite.num_tasks, "gamma": self.gamma, "hidden": self.hidden,
                     "steps": self.steps, "batch_size": self.batch_size, "lr": self.lr, "seed": context.seed,
                     "transitions": int(data.batch_size[0])}
        if artifact.exists():
            payload = load_checkpoint(artifact, required=("arguments", "quality"))
            if payload["arguments"] != arguments:
                raise SrtdError(artifact, "arguments", f"{payload['arguments']}, but this run's are {arguments}; "
                                "delete the file to fit again")
            return payload["quality"]
        fit = {k: v for k, v in arguments.items() if k != "transitions"}  # recorded only to catch another mix
        fitted = hindsight_quality(data, **fit | {"hidden": tuple(fit["hidden"])})
        folder.mkdir(parents=True, exist_ok=True)
        save_checkpoint(artifact, {"arguments": arguments, "quality": fitted})
        return fitted
