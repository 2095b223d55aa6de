"""Evaluation the way the paper reports it: per-task success on a suite, and statistics over seeds."""

from srtd_torchrl.lazy import lazy_exports

_EXPORTS = {
    "EvaluationResult": "srtd_torchrl.evaluation.evaluator",
    "SuiteEvaluator": "srtd_torchrl.evaluation.evaluator",
    "TaskScore": "srtd_torchrl.evaluation.evaluator",
    "bootstrap_iqm_ci": "srtd_torchrl.evaluation.stats",
    "iqm": "srtd_torchrl.evaluation.stats",
    "mean_ci95": "srtd_torchrl.evaluation.stats",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
