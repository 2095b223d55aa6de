"""Loss modules written here (the reference baselines, ``method=td3bc_torchrl`` / ``cql_torchrl``, use TorchRL's own
``TD3BCLoss`` and ``CQLLoss``)."""

from srtd_torchrl.objectives.critic_copies import reinitialize_critic_copies
from srtd_torchrl.objectives.embedding import SkillEmbeddingLoss, SkillRegularizedTaskLoss, TaskEmbeddingLoss
from srtd_torchrl.objectives.ensemble_critic import EnsembleCriticLoss
from srtd_torchrl.objectives.fused_cql import FusedCQLLoss
from srtd_torchrl.objectives.fused_td3bc import FusedTD3BCLoss
from srtd_torchrl.objectives.mmd import mmd
from srtd_torchrl.objectives.per_sample_td3bc import PerSampleTD3BCLoss
from srtd_torchrl.objectives.td3bc_lambda import td3bc_lambda

__all__ = [
    "EnsembleCriticLoss",
    "FusedCQLLoss",
    "FusedTD3BCLoss",
    "PerSampleTD3BCLoss",
    "SkillEmbeddingLoss",
    "SkillRegularizedTaskLoss",
    "TaskEmbeddingLoss",
    "mmd",
    "reinitialize_critic_copies",
    "td3bc_lambda",
]
