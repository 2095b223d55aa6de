"""A setting's type and range, declared once: in the signature of the constructor that takes it.

A constructor states each argument's type in its signature, and the range beside it with
``typing.Annotated``: ``alpha: Annotated[float, Range(low=0)]``, ``kernel: Annotated[str, OneOf(KERNELS)]``.
Decorated with :func:`checked`, the constructor refuses a value outside it when Python code calls
it; and because the range lives in the signature, :func:`parameter_rules` reads the same rules for
any ``_target_`` a config names, so ``srtd-train`` refuses ``method.agent.loss.alpha=-1`` before any
work, naming the file and key (:mod:`srtd_torchrl.config_checks`). Plain ``int``, ``float`` and
``bool`` parameters of a checked constructor are type-checked without an ``Annotated`` range.

Example:
    >>> @checked
    ... class Loss:
    ...     def __init__(self, *, alpha: NonNegative = 2.5, kernel: Annotated[str, OneOf(("imq", "rbf"))] = "imq"):
    ...         self.alpha = alpha
    >>> Loss(alpha=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: Loss: alpha: got -1.0, expected a number >= 0
    >>> parameter_rules(Loss)["kernel"].expected()
    "one of 'imq', 'rbf'"
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import numbers
import types
import typing
from collections.abc import Callable, Iterable, Sequence
from typing import Annotated, Any, TypeVar

T = TypeVar("T")
_CHECKED = "__checked__"  # set on a checked constructor: the function whose annotations hold its rules
_FORWARDS = "__checked_forwards__"  # set on a checked class: the constructors its **kwargs go to


@dataclasses.dataclass(frozen=True)
class Range:
    """Inclusive bounds of a number (``above_low``: greater than ``low``, not equal to it)."""

    low: float | None = None
    high: float | None = None
    above_low: bool = False


@dataclasses.dataclass(frozen=True)
class OneOf:
    """The values a string takes."""

    choices: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class Rule:
    """The kind of value a setting takes and its range.

    Args:
        kind: ``int``, ``float`` (any finite number), ``bool`` or ``str``.
        low, high: inclusive bounds, where given.
        above_low: the value must be greater than ``low``, not equal to it.
        choices: the values a ``str`` setting takes.
        each: the value is a list, and every element must hold.
        length: the list's length, where fixed.
        nullable: ``null`` is allowed (for a list, as an element).
    """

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
        if isinstance(value, bool) or not isinstance(value, numbers.Integral if self.kind is int else numbers.Real):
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


NonNegative = Annotated[float, Range(low=0)]
Positive = Annotated[float, Range(low=0, above_low=True)]
PositiveInt = Annotated[int, Range(low=1)]
NonNegativeInt = Annotated[int, Range(low=0)]
Fraction = Annotated[float, Range(low=0, high=1)]
"""A number in [0, 1] (a discount, a fraction of the data)."""
PositiveFraction = Annotated[float, Range(low=0, high=1, above_low=True)]
"""A number in (0, 1] (a Polyak coefficient)."""
Widths = Annotated[Sequence[int], Range(low=1)]
"""Hidden layer sizes: a list of integers >= 1."""


def rule_of(annotation: Any) -> Rule | None:
    """The rule a parameter's (evaluated) annotation declares; ``None`` for a type it does not check.

    Example:
        >>> rule_of(Widths).expected(), rule_of(PositiveInt | None).expected()
        ('a list, each element an integer >= 1', 'null or an integer >= 1')
    """
    nullable = False
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        rest = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(rest) != 1:
            return None
        nullable, annotation = True, rest[0]
    marks: tuple[Any, ...] = ()
    if typing.get_origin(annotation) is Annotated:
        annotation, *extra = typing.get_args(annotation)
        marks = tuple(m for m in extra if isinstance(m, (Range, OneOf)))
    kind, each, length = annotation, False, None
    if typing.get_origin(annotation) in (tuple, list, Sequence):
        items = typing.get_args(annotation)
        if not items:
            return None
        kind, each = items[0], True
        if typing.get_origin(annotation) is tuple and items[-1] is not Ellipsis:
            length = len(items)
    if kind not in (int, float, bool, str) or (kind is str and not any(isinstance(m, OneOf) for m in marks)):
        return None
    fields: dict[str, Any] = {}
    for mark in marks:
        fields.update(dataclasses.asdict(mark))
    return Rule(kind, each=each, length=length, nullable=nullable, **fields)


@functools.cache
def _own_rules(function: Callable[..., Any]) -> dict[str, Rule]:
    """The rules of ``function``'s annotated parameters, its annotations evaluated in its module."""
    names = getattr(function, "__globals__", {})
    rules = {}
    for name, parameter in inspect.signature(function).parameters.items():
        annotation = parameter.annotation
        if annotation is inspect.Parameter.empty or parameter.kind in (parameter.VAR_KEYWORD, parameter.VAR_POSITIONAL):
            continue
        if isinstance(annotation, str):
            try:
                annotation = eval(annotation, names)  # noqa: S307 -- what typing.get_type_hints does, one name at a time
            except Exception as err:
                raise TypeError(f"{function.__qualname__}: {name}: annotation {annotation!r} does not resolve "
                                f"({err})") from None
        rule = rule_of(annotation)
        if rule is not None:
            rules[name] = rule
    return rules


def parameter_rules(target: Any) -> dict[str, Rule]:
    """The rules of every setting ``target`` takes: its checked constructor's, its checked bases', and
    those of the constructors its ``**kwargs`` go to (:func:`checked`'s ``forwards_to``). A target
    nothing checked declares (another library's class) has none.
    """
    rules: dict[str, Rule] = {}
    for owner in inspect.getmro(target) if inspect.isclass(target) else (target,):
        function = owner.__dict__.get("__init__") if inspect.isclass(owner) else owner
        if hasattr(function, _CHECKED):
            for name, rule in _own_rules(getattr(function, _CHECKED)).items():
                rules.setdefault(name, rule)
        for forward in owner.__dict__.get(_FORWARDS, ()) if inspect.isclass(owner) else ():
            for name, rule in parameter_rules(forward).items():
                rules.setdefault(name, rule)
    return rules


def plain(value: Any) -> Any:
    """An OmegaConf list or mapping (what Hydra passes a constructor) as a plain one."""
    if hasattr(value, "_metadata"):  # DictConfig / ListConfig, without importing omegaconf here
        from omegaconf import OmegaConf
        return OmegaConf.to_container(value, resolve=True)
    return value


def check_arguments(owner: str, rules: dict[str, Rule], arguments: dict[str, Any]) -> None:
    """Raise ``ValueError`` naming ``owner`` and the first argument its rule refuses."""
    for name, value in arguments.items():
        rule = rules.get(name)
        if rule is not None and not rule.holds(plain(value)):
            raise ValueError(f"{owner}: {name}: got {plain(value)!r}, expected {rule.expected()}")


def checked(target: T | None = None, *, forwards_to: Iterable[Callable[..., Any]] = ()) -> Any:
    """Make a class's constructor (or a function) refuse arguments outside its annotated ranges.

    Args:
        target: the class or function (``@checked``), or ``None`` for ``@checked(forwards_to=...)``.
        forwards_to: for a class whose ``**kwargs`` are another constructor's settings, that
            constructor: its rules check those keyword arguments too.
    """
    forwards = tuple(forwards_to)

    def decorate(obj: Any) -> Any:
        function = obj.__init__ if inspect.isclass(obj) else obj
        signature = inspect.signature(function)

        keywords = next((p.name for p in signature.parameters.values() if p.kind is p.VAR_KEYWORD), None)

        @functools.cache
        def rules() -> dict[str, Rule]:  # read on first use: the defining module is complete by then
            return {**{k: r for f in forwards for k, r in parameter_rules(f).items()}, **_own_rules(function)}

        @functools.wraps(function)
        def run(*args: Any, **kwargs: Any) -> Any:
            bound = dict(signature.bind(*args, **kwargs).arguments)
            bound.update(bound.pop(keywords, {}) if keywords else {})
            check_arguments(obj.__qualname__, rules(), bound)
            return function(*args, **kwargs)

        setattr(run, _CHECKED, function)
        if not inspect.isclass(obj):
            return run
        obj.__init__ = run
        setattr(obj, _FORWARDS, forwards)
        return obj

    return decorate if target is None else decorate(target)
