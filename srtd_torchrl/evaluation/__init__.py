"""Evaluation the way the paper reports it: per-task success on a suite, and statistics over seeds."""

from srtd_torchrl.evaluation.evaluator import EvaluationResult, SuiteEvaluator, TaskScore
from srtd_torchrl.evaluation.stats import bootstrap_iqm_ci, iqm, mean_ci95

__all__ = ["EvaluationResult", "SuiteEvaluator", "TaskScore", "bootstrap_iqm_ci", "iqm", "mean_ci95"]
