"""The offline training loop: updates, logging, periodic evaluation, checkpoints and resume."""

from srtd_torchrl.trainers.checkpoint import load_checkpoint, save_checkpoint
from srtd_torchrl.trainers.offline import OfflineTrainer, TrainingOutcome

__all__ = ["OfflineTrainer", "TrainingOutcome", "load_checkpoint", "save_checkpoint"]
