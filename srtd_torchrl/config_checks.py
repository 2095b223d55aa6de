"""Type, range and choice checks of a composed config, before any work starts.

Hydra types an override by its look: ``method.agent.loss.alpha=abc`` arrives as a string and
``seed=-3`` as a negative integer. Unchecked, such a value fails as a traceback deep in
training or collection, after the data is loaded or the embedding pre-trained, or does not fail
at all (a negative ``alpha`` trains an actor that minimizes Q). :func:`check_settings` raises an
:class:`~srtd_torchrl.errors.SrtdError` for the first value that breaks its rule, naming the
config file of the key's group (``conf/method/td3bc.yaml: agent.loss.alpha: got 'abc', expected a
number >= 0``). A key the config does not have (another method's) is not checked.

Each setting's rule has one home:

- a key under a ``_target_`` (a method, its loss, a stage, a body): the target's constructor
  signature (:mod:`srtd_torchrl.settings`), read here for whatever target the config names, so
  that a user's own loss or stage is checked by its own annotations;
- a key of TorchRL's own losses, whose signatures this package cannot annotate:
  :data:`TORCHRL_RULES`;
- a key the apps read themselves (``seed``, ``env.*``, ``scale.*``): a row of
  :data:`TRAIN_SETTINGS` or :data:`COLLECT_SETTINGS`.

Example:
    >>> from omegaconf import OmegaConf
    >>> check_settings(OmegaConf.create({"seed": -3}), [Setting("seed", Rule(int, low=0))], root="conf/train.yaml")
    Traceback (most recent call last):
    ...
    srtd_torchrl.errors.SrtdError: conf/train.yaml: seed: got -3, expected an integer >= 0
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator
from typing import Any

from hydra.utils import get_object
from omegaconf import DictConfig, OmegaConf
from torchrl.objectives import CQLLoss, TD3BCLoss

from srtd_torchrl.conditioning import CONDITIONINGS
from srtd_torchrl.envs.metaworld_configurations import CONFIGURATIONS
from srtd_torchrl.envs.rewards import REWARD_TRANSFORMS
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.modules.normalization import make_normalizer
from srtd_torchrl.objectives.fused_cql import DISTANCE_LOSSES
from srtd_torchrl.settings import Rule, parameter_rules, plain

GROUPS = ("method", "scale", "env", "dataset")  # config groups: a key under one is reported in its file
_ABSENT = object()


@dataclasses.dataclass(frozen=True)
class Setting:
    """A key of a composed config (a last part ``*``: every entry of a mapping) and its rule."""

    key: str
    rule: Rule


TORCHRL_RULES: dict[type, dict[str, Rule]] = {
    TD3BCLoss: {
        "bounds": Rule(float, each=True, length=2),
        "loss_function": Rule(str, choices=DISTANCE_LOSSES),
        "alpha": Rule(float, low=0),
        "policy_noise": Rule(float, low=0),
        "noise_clip": Rule(float, low=0),
    },
    CQLLoss: {
        "loss_function": Rule(str, choices=DISTANCE_LOSSES),
        "num_random": Rule(int, low=1),
        "temperature": Rule(float, low=0, above_low=True),
        "min_q_weight": Rule(float, low=0),
        "fixed_alpha": Rule(bool),
        "alpha_init": Rule(float, low=0, above_low=True),
        "with_lagrange": Rule(bool),
        "lagrange_thresh": Rule(float),
        "deterministic_backup": Rule(bool),
        "max_q_backup": Rule(bool),
    },
}
"""The settings of TorchRL's losses the shipped methods use (``method=td3bc_torchrl|cql_torchrl|pcgrad_torchrl``),
for them and any subclass."""


def target_rules(target: Any) -> dict[str, Rule]:
    """The rules of a ``_target_``'s settings: its signature's, else TorchRL's rows for its loss class."""
    rules = dict(parameter_rules(target))
    for owner in target.__mro__ if isinstance(target, type) else ():
        for name, rule in TORCHRL_RULES.get(owner, {}).items():
            rules.setdefault(name, rule)
    return rules


def target_settings(cfg: DictConfig, prefix: str = "") -> Iterator[Setting]:
    """A :class:`Setting` for each key of each ``_target_`` node in ``cfg`` that its target declares a rule for.

    A target that does not import yields none: instantiating it reports that, with its path.
    """
    target = cfg.get("_target_")
    if isinstance(target, str):
        try:
            rules = target_rules(get_object(target))
        except (ImportError, AttributeError, ValueError):
            rules = {}
        yield from (Setting(f"{prefix}{name}", rules[name]) for name in cfg if name in rules)
    for name in cfg:
        child = cfg._get_node(name)
        if isinstance(child, DictConfig):
            yield from target_settings(child, f"{prefix}{name}.")


def _entries(cfg: DictConfig, key: str) -> Iterator[tuple[str, Any]]:
    """``(full key, plain value)`` for a setting's key: none when absent, each entry for ``*``."""
    parent, _, last = key.rpartition(".")
    if last != "*":
        node = OmegaConf.select(cfg, key, default=_ABSENT)
        if node is not _ABSENT:
            yield key, plain(node)
        return
    mapping = OmegaConf.select(cfg, parent, default=_ABSENT)
    if isinstance(mapping, DictConfig):
        for name in mapping:
            yield f"{parent}.{name}", plain(mapping[name])


def _where(cfg: DictConfig, key: str, root: str) -> tuple[str, str]:
    """The config file a key is reported in, and the key relative to it."""
    group, _, rest = key.partition(".")
    if group in GROUPS and rest and isinstance(cfg.get(group), DictConfig) and "name" in cfg[group]:
        return f"conf/{group}/{cfg[group].name}.yaml", rest
    return root, key


def check_settings(cfg: DictConfig, settings: Iterable[Setting], *, root: str) -> None:
    """Raise :class:`SrtdError` for the first value of ``cfg`` that breaks its rule.

    Args:
        cfg: the composed config.
        settings: the rows of the keys the app reads itself; the keys of every ``_target_`` in
            ``cfg`` are checked too (:func:`target_settings`).
        root: the file reported for a top-level key (``conf/train.yaml``).
    """
    for setting in [*settings, *target_settings(cfg)]:
        for key, value in _entries(cfg, setting.key):
            if not setting.rule.holds(value):
                where, relative = _where(cfg, key, root)
                raise SrtdError(where, relative, f"got {value!r}, expected {setting.rule.expected()}")


def _row(key: str, kind: type, **bounds: Any) -> Setting:
    return Setting(key, Rule(kind, **bounds))


def _positive(key: str, kind: type = float) -> Setting:
    return _row(key, kind, low=1 if kind is int else 0, above_low=kind is not int)


def _fraction(key: str) -> Setting:
    return _row(key, float, low=0, high=1)


TRAIN_SETTINGS: tuple[Setting, ...] = (
    _row("seed", int, low=0),
    _row("flush_denormal", bool),
    _row("env.max_episode_steps", int, low=1),
    _row("env.benchmark_seed", int, low=0),
    _row("env.configurations", str, choices=CONFIGURATIONS),
    _row("env.reward_transform", str, choices=REWARD_TRANSFORMS),
    _row("dataset.seed", int, low=0),
    _positive("scale.max_episode_steps", int),
    _row("scale.train.updates.*", int, low=0),
    _positive("scale.train.batch_size", int),
    _row("scale.train.eval_every", int, low=0),
    _positive("scale.train.eval_episodes", int),
    _positive("scale.train.checkpoint_every", int),
    _positive("scale.train.log_every", int),
    Setting("scale.train.normalize_observations", parameter_rules(make_normalizer)["mode"]),
    _positive("scale.embedding.epochs", int),
    _positive("scale.embedding.batch_size", int),
    _positive("scale.embedding.checkpoint_every", int),
    _positive("scale.embedding.log_every", int),
    _positive("scale.embedding.hca_steps", int),
    _row("method.conditioning", str, choices=CONDITIONINGS),
    _row("method.elite_fraction", float, low=0, high=1, above_low=True),
)
"""What ``srtd-train`` checks first (:func:`srtd_torchrl.train.prepare`)."""

COLLECT_SETTINGS: tuple[Setting, ...] = (
    _row("seed", int, low=0),
    _row("collect_seed", int, low=0),
    _row("env.max_episode_steps", int, low=1),
    _row("env.benchmark_seed", int, low=0),
    _row("env.configurations", str, choices=CONFIGURATIONS),
    _row("env.reward_transform", str, choices=REWARD_TRANSFORMS),
    _positive("scale.max_episode_steps", int),
    _positive("scale.episodes.*", int),
    _fraction("scale.datasets.me_expert_fraction"),
    _fraction("scale.datasets.rp_mr_fraction"),
    _positive("scale.datasets.mixepi_rotation_steps", int),
    _positive("scale.sac.total_steps", int),
    _positive("scale.sac.snapshot_every", int),
    _positive("scale.sac.checkpoint_every", int),
    _positive("scale.sac.eval_episodes", int),
    _row("scale.sac.expert_success", float, low=0),  # above 1: never met, the whole budget runs
    _positive("scale.sac.hyperparameters.learning_rate"),
    _positive("scale.sac.hyperparameters.buffer_size", int),
    _positive("scale.sac.hyperparameters.batch_size", int),
    _row("scale.sac.hyperparameters.learning_starts", int, low=0),
    _fraction("scale.sac.hyperparameters.gamma"),
    _row("scale.sac.hyperparameters.tau", float, low=0, high=1, above_low=True),
    _row("scale.sac.hyperparameters.gradient_steps", int, low=-1),  # SB3: -1, as many as env steps
    _row("scale.scripted.noise_levels", float, low=0, each=True, nullable=True),
    _positive("scale.scripted.episodes_per_level", int),
    _positive("scale.scripted.eval_episodes", int),
    _row("scale.scripted.expert_success", float, low=0),  # above 1: never met, the whole budget runs
    _row("scale.scripted.noise_correlation", float, low=0, high=0.999),
)
"""What ``srtd-collect`` checks first (:func:`data_collection.collect.run_collection`)."""
