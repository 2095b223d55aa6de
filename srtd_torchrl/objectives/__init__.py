"""Loss modules written here (the one-hot baselines use TorchRL's own ``TD3BCLoss`` and ``CQLLoss``)."""

from srtd_torchrl.objectives.embedding import SkillEmbeddingLoss, SkillRegularizedTaskLoss, TaskEmbeddingLoss
from srtd_torchrl.objectives.mmd import mmd

__all__ = ["SkillEmbeddingLoss", "SkillRegularizedTaskLoss", "TaskEmbeddingLoss", "mmd"]
