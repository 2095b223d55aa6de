"""The offline training loop: updates, logging, periodic evaluation, checkpoints and resume."""

from srtd_torchrl.lazy import lazy_exports

_EXPORTS = {
    "OfflineTrainer": "srtd_torchrl.trainers.offline",
    "TrainingOutcome": "srtd_torchrl.trainers.offline",
    "load_checkpoint": "srtd_torchrl.trainers.checkpoint",
    "save_checkpoint": "srtd_torchrl.trainers.checkpoint",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
