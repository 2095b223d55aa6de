"""A method's stages: what runs between loading the mix and building the agent (``conf/stage/``).

- :class:`EpisodeReturnQuality`, :class:`HindsightQuality`: the quality ``R(s, a)`` that weights L_SR;
- :class:`EmbeddingStage`: SRTD's and TE's embedding pre-training and its diagnostics;
- :class:`TaskRewards`: CDS's reward of every transition under every task;
- :class:`ImaginaryDemonstrations`: SRTD+ID's imagined transitions.

A custom stage subclasses :class:`Stage` and is listed under ``method.stages`` with its ``_target_``.
:class:`StageCache` shares finished stages between runs (``stage_cache``).
"""

from srtd_torchrl.stages.base import Stage, StageContext
from srtd_torchrl.stages.cache import StageCache
from srtd_torchrl.stages.embedding import STAGE_FILE, EmbeddingStage, load_embedding_learner
from srtd_torchrl.stages.imaginary import ImaginaryDemonstrations
from srtd_torchrl.stages.pipeline import build_stages, check_stages, run_stages
from srtd_torchrl.stages.quality import HCA_FILE, EpisodeReturnQuality, HindsightQuality
from srtd_torchrl.stages.task_rewards import TaskRewards

__all__ = ["HCA_FILE", "STAGE_FILE", "EmbeddingStage", "EpisodeReturnQuality", "HindsightQuality",
           "ImaginaryDemonstrations", "Stage", "StageCache", "StageContext", "TaskRewards", "build_stages",
           "check_stages", "load_embedding_learner", "run_stages"]
