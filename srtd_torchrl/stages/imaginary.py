"""SRTD+ID's imaginary demonstrations: transitions the skill and task decoders imagine, added to the agent's data.

The stage runs after the conditioning has written each real transition's ``z``: an imagined
transition carries the ``z`` it was imagined from as its ``task_context``. It scores the decoders
on real transitions first (``imagination_quality`` in ``results.json``, with a warning where a
decoder does no better than each task's mean), and records how many transitions it added
(``imagined_transitions``). The demonstrations are a seeded function of the finished embedding
stage, so a rerun makes the same ones again instead of storing them.

Example:
    >>> stage = ImaginaryDemonstrations(mode="paper", amount=0.5)
    >>> sorted(stage.needs), stage.after_conditioning
    (['embedding', 'skills'], True)
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from srtd_torchrl.embedding.imaginary import MODES, imaginary_demonstrations, with_imagined
from srtd_torchrl.embedding.imagination_quality import imagination_quality, warn_of_poor_imagination
from srtd_torchrl.settings import NonNegative, OneOf, PositiveFraction, PositiveInt, checked
from srtd_torchrl.stages.base import Stage, StageContext


@checked
class ImaginaryDemonstrations(Stage):
    """Imagine ``amount`` x the real transitions (``mode="paper"``, appendix B.4) or the authors' rollouts.

    Keyword Args:
        mode: ``"paper"``: one imagined step from each of ``amount * N`` drawn real transitions;
            ``"authors"``: rollouts of ``rollout_steps`` from every real transition but episode ends,
            with noise of ``noise_std`` on the skill latent.
        amount: the share of real transitions imagined from (paper mode).
        noise_std: the noise on the skill decoder's latent (authors mode).
        rollout_steps: imagined steps per rollout (authors mode).
    """

    needs = frozenset({"embedding", "skills"})  # the skill decoder imagines the actions: SRTD's, not TE's
    conditionings = ("embedding",)
    after_conditioning = True

    def __init__(self, *, mode: Annotated[str, OneOf(MODES)] = "paper", amount: PositiveFraction = 0.5,
                 noise_std: NonNegative = 0.1, rollout_steps: PositiveInt = 4) -> None:
        self.settings = {"mode": mode, "amount": float(amount), "noise_std": float(noise_std),
                         "rollout_steps": int(rollout_steps)}

    def run(self, context: StageContext, folder: Path) -> None:
        learner, data = context.embedding.learner, context.mix.data
        imagined = imaginary_demonstrations(data, learner, seed=context.seed, **self.settings)
        quality = imagination_quality(data, learner, seed=context.seed)
        warn_of_poor_imagination(quality, embedding_epochs=int(context.scale.embedding.epochs),
                                 sr_weight=learner.sr_weight)
        context.data = with_imagined(context.data, imagined)
        context.report["imagined_transitions"] = imagined.batch_size[0]
        context.report["imagination_quality"] = quality.as_dict()
