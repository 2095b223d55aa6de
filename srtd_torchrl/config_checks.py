"""Type, range and choice checks of a composed config, before any work starts.

Hydra types an override by its look: ``method.agent.loss.alpha=abc`` arrives as a string and
``seed=-3`` as a negative integer. Unchecked, such a value fails as a traceback deep in
training or collection, after the data is loaded or the embedding pre-trained, or does not fail
at all (a negative ``alpha`` trains an actor that minimizes Q). Each :class:`Setting` names a
key of the composed config, the kind of value it takes and its range; :func:`check_settings`
raises an :class:`~srtd_torchrl.errors.SrtdError` for the first one that does not hold, naming
the config file of the key's group (``conf/method/td3bc.yaml: agent.loss.alpha: got 'abc', expected
a number >= 0``). A key the config does not have (another method's) is not checked.

Example:
    >>> from omegaconf import OmegaConf
    >>> check_settings(OmegaConf.create({"seed": -3}), [Setting("seed", int, low=0)], root="conf/train.yaml")
    Traceback (most recent call last):
    ...
    srtd_torchrl.errors.SrtdError: conf/train.yaml: seed: got -3, expected an integer >= 0
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from srtd_torchrl.conditioning import CONDITIONINGS
from srtd_torchrl.embedding.imaginary import MODES as IMAGINARY_MODES
from srtd_torchrl.envs.metaworld_configurations import CONFIGURATIONS
from srtd_torchrl.envs.rewards import REWARD_TRANSFORMS
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.methods.pcgrad import TD3BC_GRADIENT_MODES
from srtd_torchrl.modules.normalization import NORMALIZATIONS
from srtd_torchrl.objectives.ensemble_critic import PRECISIONS
from srtd_torchrl.objectives.mmd import KERNELS

GROUPS = ("method", "scale", "env", "dataset")  # config groups: a key under one is reported in its file
DISTANCE_LOSSES = ("l2", "l1", "smooth_l1")  # what torchrl.objectives.utils.distance_loss takes
_ABSENT = object()


@dataclasses.dataclass(frozen=True)
class Setting:
    """One key of a composed config: the kind of value it takes and its range.

    Args:
        key: dotted path in the composed config; a last part ``*`` means every entry of a mapping.
        kind: ``int``, ``float`` (any finite number), ``bool`` or ``str``.
        low, high: inclusive bounds, where given.
        above_low: the value must be greater than ``low``, not equal to it.
        choices: the values a ``str`` setting takes.
        each: the value is a list, and every element must hold.
        length: the list's length, where fixed.
        nullable: ``null`` is allowed (for a list, as an element).
    """

    key: str
    kind: type
    low: float | None = None
    high: float | None = None
    above_low: bool = False
    choices: tuple[str, ...] = ()
    each: bool = False
    length: int | None = None
    nullable: bool = False

    def holds(self, value: Any) -> bool:
        if self.each:
            return (isinstance(value, (list, tuple)) and self.length in (None, len(value))
                    and all(self._holds_one(v) for v in value))
        return self._holds_one(value)

    def _holds_one(self, value: Any) -> bool:
        if value is None:
            return self.nullable
        if self.kind is bool:
            return isinstance(value, bool)
        if self.kind is str:
            return isinstance(value, str) and value in self.choices
        if isinstance(value, bool) or not isinstance(value, int if self.kind is int else (int, float)):
            return False
        if not math.isfinite(value):
            return False
        if self.low is not None and (value < self.low or (self.above_low and value == self.low)):
            return False
        return self.high is None or value <= self.high

    def expected(self) -> str:
        if self.kind is bool:
            one = "true or false"
        elif self.kind is str:
            one = "one of " + ", ".join(repr(c) for c in self.choices)
        else:
            one = "an integer" if self.kind is int else "a number"
            if self.low is not None and self.high is not None:
                one += f" in {'(' if self.above_low else '['}{self.low:g}, {self.high:g}]"
            elif self.low is not None:
                one += f" {'>' if self.above_low else '>='} {self.low:g}"
            elif self.high is not None:
                one += f" <= {self.high:g}"
        if self.nullable:
            one = f"null or {one}"
        if not self.each:
            return one
        return f"a list of {self.length}, each element {one}" if self.length else f"a list, each element {one}"


def _entries(cfg: DictConfig, key: str) -> Iterator[tuple[str, Any]]:
    """``(full key, plain value)`` for a setting's key: none when absent, each entry for ``*``."""
    parent, _, last = key.rpartition(".")
    if last != "*":
        node = OmegaConf.select(cfg, key, default=_ABSENT)
        if node is not _ABSENT:
            yield key, _plain(node)
        return
    mapping = OmegaConf.select(cfg, parent, default=_ABSENT)
    if isinstance(mapping, DictConfig):
        for name in mapping:
            yield f"{parent}.{name}", _plain(mapping[name])


def _plain(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, (DictConfig, ListConfig)) else node


def _where(cfg: DictConfig, key: str, root: str) -> tuple[str, str]:
    """The config file a key is reported in, and the key relative to it."""
    group, _, rest = key.partition(".")
    if group in GROUPS and rest and isinstance(cfg.get(group), DictConfig) and "name" in cfg[group]:
        return f"conf/{group}/{cfg[group].name}.yaml", rest
    return root, key


def check_settings(cfg: DictConfig, settings: Iterable[Setting], *, root: str) -> None:
    """Raise :class:`SrtdError` for the first setting ``cfg`` breaks.

    Args:
        cfg: the composed config.
        settings: the checks.
        root: the file reported for a top-level key (``conf/train.yaml``).
    """
    for setting in settings:
        for key, value in _entries(cfg, setting.key):
            if not setting.holds(value):
                where, relative = _where(cfg, key, root)
                raise SrtdError(where, relative, f"got {value!r}, expected {setting.expected()}")


def _positive(key: str, kind: type = float) -> Setting:
    return Setting(key, kind, low=1 if kind is int else 0, above_low=kind is not int)


def _fraction(key: str) -> Setting:
    return Setting(key, float, low=0, high=1)


def _widths(key: str) -> Setting:
    return Setting(key, int, low=1, each=True)


TRAIN_SETTINGS: tuple[Setting, ...] = (
    Setting("seed", int, low=0),
    Setting("flush_denormal", bool),
    Setting("env.max_episode_steps", int, low=1),
    Setting("env.benchmark_seed", int, low=0),
    Setting("env.configurations", str, choices=CONFIGURATIONS),
    Setting("env.reward_transform", str, choices=REWARD_TRANSFORMS),
    Setting("dataset.seed", int, low=0),
    _positive("scale.max_episode_steps", int),
    Setting("scale.train.updates.*", int, low=0),
    _positive("scale.train.batch_size", int),
    Setting("scale.train.eval_every", int, low=0),
    _positive("scale.train.eval_episodes", int),
    _positive("scale.train.checkpoint_every", int),
    _positive("scale.train.log_every", int),
    Setting("scale.train.normalize_observations", str, choices=NORMALIZATIONS),
    _positive("scale.embedding.epochs", int),
    _positive("scale.embedding.batch_size", int),
    _positive("scale.embedding.checkpoint_every", int),
    _positive("scale.embedding.log_every", int),
    _positive("scale.embedding.hca_steps", int),
    _widths("method.agent.hidden"),
    _positive("method.agent.lr"),
    _positive("method.agent.actor_lr"),
    _positive("method.agent.critic_lr"),
    _fraction("method.agent.gamma"),
    Setting("method.agent.tau", float, low=0, high=1, above_low=True),
    _positive("method.agent.policy_delay", int),
    Setting("method.agent.compile", bool),
    Setting("method.agent.percentile", float, low=0, high=100),
    _positive("method.stages.embedding.n", int),
    Setting("method.conditioning", str, choices=CONDITIONINGS),
    Setting("method.agent.precision", str, choices=tuple(PRECISIONS)),
    Setting("method.agent.gradient_mode", str, choices=TD3BC_GRADIENT_MODES),
    Setting("method.agent.seed", int, low=0),
    _positive("method.agent.body.layers", int),
    _positive("method.agent.body.modules", int),
    _positive("method.agent.body.hidden", int),
    _positive("method.agent.body.representation", int),
    Setting("method.agent.loss.bounds", float, each=True, length=2),
    Setting("method.agent.loss.loss_function", str, choices=DISTANCE_LOSSES),
    Setting("method.agent.loss.alpha", float, low=0),
    Setting("method.agent.loss.policy_noise", float, low=0),
    Setting("method.agent.loss.noise_clip", float, low=0),
    _positive("method.agent.loss.num_random", int),
    _positive("method.agent.loss.temperature"),
    Setting("method.agent.loss.min_q_weight", float, low=0),
    Setting("method.agent.loss.fixed_alpha", bool),
    _positive("method.agent.loss.alpha_init"),
    Setting("method.agent.loss.with_lagrange", bool),
    Setting("method.agent.loss.lagrange_thresh", float),
    Setting("method.agent.loss.deterministic_backup", bool),
    Setting("method.agent.loss.max_q_backup", bool),
    _positive("method.agent.loss.chunk_rows", int),
    _positive("method.stages.embedding.latent_dim", int),
    _widths("method.stages.embedding.skill_hidden"),
    _widths("method.stages.embedding.task_hidden"),
    _positive("method.stages.embedding.lr"),
    Setting("method.stages.embedding.weight_decay", float, low=0),
    Setting("method.stages.embedding.mmd_weight", float, low=0),
    Setting("method.stages.embedding.sr_weight", float, low=0),
    Setting("method.stages.embedding.kernel", str, choices=KERNELS),
    _positive("method.stages.embedding.kernel_scale"),
    Setting("method.stages.embedding.residual_task_decoder", bool),
    _fraction("method.stages.quality.gamma"),
    Setting("method.stages.quality.normalize", bool),
    Setting("method.stages.imaginary.mode", str, choices=IMAGINARY_MODES),
    Setting("method.stages.imaginary.amount", float, low=0, high=1, above_low=True),
    Setting("method.stages.imaginary.noise_std", float, low=0),
    _positive("method.stages.imaginary.rollout_steps", int),
    _widths("method.stages.quality.hidden"),
    _positive("method.stages.quality.steps", int),
    _positive("method.stages.quality.batch_size", int),
    _positive("method.stages.quality.lr"),
)
"""What ``srtd-train`` checks first (:func:`srtd_torchrl.train.prepare`)."""

COLLECT_SETTINGS: tuple[Setting, ...] = (
    Setting("seed", int, low=0),
    Setting("collect_seed", int, low=0),
    Setting("env.max_episode_steps", int, low=1),
    Setting("env.benchmark_seed", int, low=0),
    Setting("env.configurations", str, choices=CONFIGURATIONS),
    Setting("env.reward_transform", str, choices=REWARD_TRANSFORMS),
    _positive("scale.max_episode_steps", int),
    _positive("scale.episodes.*", int),
    _fraction("scale.datasets.me_expert_fraction"),
    _fraction("scale.datasets.rp_mr_fraction"),
    _positive("scale.datasets.mixepi_rotation_steps", int),
    _positive("scale.sac.total_steps", int),
    _positive("scale.sac.snapshot_every", int),
    _positive("scale.sac.checkpoint_every", int),
    _positive("scale.sac.eval_episodes", int),
    Setting("scale.sac.expert_success", float, low=0),  # above 1: never met, the whole budget runs
    _positive("scale.sac.hyperparameters.learning_rate"),
    _positive("scale.sac.hyperparameters.buffer_size", int),
    _positive("scale.sac.hyperparameters.batch_size", int),
    Setting("scale.sac.hyperparameters.learning_starts", int, low=0),
    _fraction("scale.sac.hyperparameters.gamma"),
    Setting("scale.sac.hyperparameters.tau", float, low=0, high=1, above_low=True),
    Setting("scale.sac.hyperparameters.gradient_steps", int, low=-1),  # SB3: -1, as many as env steps
    Setting("scale.scripted.noise_levels", float, low=0, each=True, nullable=True),
    _positive("scale.scripted.episodes_per_level", int),
    _positive("scale.scripted.eval_episodes", int),
    Setting("scale.scripted.expert_success", float, low=0),  # above 1: never met, the whole budget runs
    Setting("scale.scripted.noise_correlation", float, low=0, high=0.999),
)
"""What ``srtd-collect`` checks first (:func:`data_collection.collect.run_collection`)."""
