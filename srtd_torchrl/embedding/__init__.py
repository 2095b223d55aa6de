"""SRTD's embedding stage: skill and task embeddings, the conditioning they give the agent,
imaginary demonstrations (SRTD+ID) and hindsight quality estimates (SRTD+HCA)."""

from srtd_torchrl.embedding.conditioning import EmbeddingConditioning, RollingWindowContext
from srtd_torchrl.embedding.imaginary import IMAGINED, imaginary_demonstrations
from srtd_torchrl.embedding.learner import EmbeddingLearner

__all__ = ["IMAGINED", "EmbeddingConditioning", "EmbeddingLearner", "RollingWindowContext", "imaginary_demonstrations"]
