"""srtd-torchrl: Skills Regularized Task Decomposition for multi-task offline RL, on TorchRL.

The public surface, one name per pipeline stage (each has a docstring with an example):

* suites: :func:`get_suite`, :func:`make_torchrl_env`, :func:`make_suite_env`
* datasets: :class:`DatasetStore`, :func:`load_dataset`, :func:`write_dataset`, :class:`MixSpec`,
  :func:`named_mix`, :func:`load_mix`, :func:`make_mix_buffer`
* networks: :func:`make_deterministic_actor`, :func:`make_qvalue`, :class:`EnsembleMLP`, :class:`SoftModularBody`
* losses: :class:`FusedTD3BCLoss`, :class:`FusedCQLLoss`, :class:`SkillRegularizedTaskLoss`,
  :class:`SkillEmbeddingLoss`, :class:`TaskEmbeddingLoss` (the reference TD3+BC and CQL use TorchRL's
  ``TD3BCLoss`` and ``CQLLoss``)
* methods: :class:`FusedTD3BC`, :class:`TD3BC`, :class:`FusedCQL`, :class:`CQL`, :class:`CDS`, :class:`PCGradTD3BC`,
  :class:`EmbeddingLearner`
* training and evaluation: :class:`OfflineTrainer`, :class:`SuiteEvaluator`,
  :class:`OneHotConditioning`, :class:`EmbeddingConditioning`

Example: train TD3+BC on a mix from Python, with the same trainer the Hydra app uses.

    >>> import srtd_torchrl as srtd
    >>> mix = srtd.load_mix(srtd.DatasetStore("data"), srtd.named_mix("me10"))  # doctest: +SKIP
    >>> conditioning = srtd.OneHotConditioning(num_tasks=10)  # doctest: +SKIP
    >>> conditioning.annotate(mix.data)  # doctest: +SKIP
    >>> buffer = srtd.make_mix_buffer(mix, batch_size=256, seed=0)  # doctest: +SKIP
    >>> method = srtd.TD3BC(observation_dim=39, context_dim=10, action_dim=4)  # doctest: +SKIP
    >>> srtd.OfflineTrainer(method=method, buffer=buffer, total_updates=1000, run_dir="run").train()  # doctest: +SKIP
"""

from srtd_torchrl.threads import wait_passively

wait_passively()  # before anything below imports torch, whose OpenMP runtime reads the policy once (threads.py)

from srtd_torchrl.conditioning import OneHotConditioning
from srtd_torchrl.config import named_mix
from srtd_torchrl.data import DatasetStore, MixSpec, load_dataset, load_mix, make_mix_buffer, write_dataset
from srtd_torchrl.embedding import EmbeddingConditioning, EmbeddingLearner
from srtd_torchrl.envs import get_suite, make_suite_env, make_torchrl_env
from srtd_torchrl.evaluation import SuiteEvaluator
from srtd_torchrl.methods import CDS, CQL, TD3BC, FusedCQL, FusedTD3BC, OfflineMethod, PCGradTD3BC
from srtd_torchrl.modules import EnsembleMLP, SoftModularBody, make_deterministic_actor, make_qvalue
from srtd_torchrl.objectives import (
    FusedCQLLoss,
    FusedTD3BCLoss,
    SkillEmbeddingLoss,
    SkillRegularizedTaskLoss,
    TaskEmbeddingLoss,
)
from srtd_torchrl.trainers import OfflineTrainer

__version__ = "0.1.0"

__all__ = [
    "CDS",
    "CQL",
    "EnsembleMLP",
    "FusedCQL",
    "FusedCQLLoss",
    "FusedTD3BC",
    "FusedTD3BCLoss",
    "TD3BC",
    "DatasetStore",
    "EmbeddingConditioning",
    "EmbeddingLearner",
    "MixSpec",
    "OfflineMethod",
    "OfflineTrainer",
    "OneHotConditioning",
    "PCGradTD3BC",
    "SkillEmbeddingLoss",
    "SkillRegularizedTaskLoss",
    "SoftModularBody",
    "SuiteEvaluator",
    "TaskEmbeddingLoss",
    "get_suite",
    "load_dataset",
    "load_mix",
    "make_deterministic_actor",
    "make_mix_buffer",
    "make_qvalue",
    "make_suite_env",
    "make_torchrl_env",
    "named_mix",
    "write_dataset",
]
