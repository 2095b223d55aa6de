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

from srtd_torchrl.lazy import lazy_exports  # noqa: E402

_EXPORTS = {  # name: the module it comes from, imported on first use (srtd_torchrl/lazy.py)
    "OneHotConditioning": "srtd_torchrl.conditioning",
    "named_mix": "srtd_torchrl.data.named_mixes",
    "DatasetStore": "srtd_torchrl.data",
    "MixSpec": "srtd_torchrl.data",
    "load_dataset": "srtd_torchrl.data",
    "load_mix": "srtd_torchrl.data",
    "make_mix_buffer": "srtd_torchrl.data",
    "write_dataset": "srtd_torchrl.data",
    "EmbeddingConditioning": "srtd_torchrl.embedding",
    "EmbeddingLearner": "srtd_torchrl.embedding",
    "get_suite": "srtd_torchrl.envs",
    "make_suite_env": "srtd_torchrl.envs",
    "make_torchrl_env": "srtd_torchrl.envs",
    "SuiteEvaluator": "srtd_torchrl.evaluation",
    "CDS": "srtd_torchrl.methods",
    "CQL": "srtd_torchrl.methods",
    "FusedCQL": "srtd_torchrl.methods",
    "FusedTD3BC": "srtd_torchrl.methods",
    "OfflineMethod": "srtd_torchrl.methods",
    "PCGradTD3BC": "srtd_torchrl.methods",
    "TD3BC": "srtd_torchrl.methods",
    "EnsembleMLP": "srtd_torchrl.modules",
    "SoftModularBody": "srtd_torchrl.modules",
    "make_deterministic_actor": "srtd_torchrl.modules",
    "make_qvalue": "srtd_torchrl.modules",
    "FusedCQLLoss": "srtd_torchrl.objectives",
    "FusedTD3BCLoss": "srtd_torchrl.objectives",
    "SkillEmbeddingLoss": "srtd_torchrl.objectives",
    "SkillRegularizedTaskLoss": "srtd_torchrl.objectives",
    "TaskEmbeddingLoss": "srtd_torchrl.objectives",
    "OfflineTrainer": "srtd_torchrl.trainers",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__version__ = "0.1.0"

__all__ = sorted(_EXPORTS)
