"""Networks, built once here and shared by every method."""

from srtd_torchrl.modules.agents import (
    TASK_CONTEXT,
    make_deterministic_actor,
    make_ensemble_qvalue,
    make_qvalue,
    make_tanh_gaussian_actor,
)
from srtd_torchrl.modules.body_ensemble import BodyEnsemble
from srtd_torchrl.modules.ensemble import EnsembleMLP
from srtd_torchrl.modules.mlp import ConcatMLP, he_init, make_mlp, mlp_body
from srtd_torchrl.modules.normalization import NORMALIZATIONS, ObservationNormalizer, make_normalizer
from srtd_torchrl.modules.row_threads import mlp_over_row_blocks
from srtd_torchrl.modules.softmod import SoftModularBody

__all__ = [
    "NORMALIZATIONS",
    "TASK_CONTEXT",
    "BodyEnsemble",
    "ConcatMLP",
    "EnsembleMLP",
    "ObservationNormalizer",
    "SoftModularBody",
    "he_init",
    "make_deterministic_actor",
    "make_ensemble_qvalue",
    "make_mlp",
    "make_normalizer",
    "make_qvalue",
    "mlp_body",
    "mlp_over_row_blocks",
    "make_tanh_gaussian_actor",
]
