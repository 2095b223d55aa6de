"""A setting's range is declared in its constructor's signature, enforced there and read by the config checks."""

import inspect
from collections.abc import Sequence
from typing import Annotated

import numpy as np
import pytest
import yaml
from hydra.utils import get_object
from omegaconf import OmegaConf

from srtd_torchrl.config import config_dir
from srtd_torchrl.config_checks import target_rules
from srtd_torchrl.embedding import EmbeddingLearner
from srtd_torchrl.methods import CDS, FusedTD3BC
from srtd_torchrl.settings import (
    Fraction,
    NonNegative,
    OneOf,
    PositiveInt,
    Range,
    Rule,
    Widths,
    checked,
    parameter_rules,
    rule_of,
)
from srtd_torchrl.stages import EmbeddingStage


@checked
class Base:
    def __init__(self, *, rate: NonNegative = 1.0, width: PositiveInt = 4, flag: bool = False, name: str = "x") -> None:
        self.rate = rate


@checked
class Child(Base):
    def __init__(self, *, share: Fraction = 0.5, **base) -> None:
        super().__init__(**base)


@checked(forwards_to=[Base])
class Holder:
    def __init__(self, *, mode: Annotated[str, OneOf(("a", "b"))] = "a", **settings) -> None:
        self.settings = settings


def test_annotations_give_rules():
    assert rule_of(NonNegative) == Rule(float, low=0)
    assert rule_of(Widths) == Rule(int, low=1, each=True)
    assert rule_of(PositiveInt | None) == Rule(int, low=1, nullable=True)
    assert rule_of(tuple[float, float]) == Rule(float, each=True, length=2)
    assert rule_of(Annotated[Sequence[float], Range(low=0)]) == Rule(float, low=0, each=True)
    assert rule_of(bool) == Rule(bool) and rule_of(int) == Rule(int)
    assert rule_of(Annotated[str, OneOf(("l1", "l2"))]) == Rule(str, choices=("l1", "l2"))
    for unchecked in (str, str | float, object, list, inspect.Parameter.empty):
        assert rule_of(unchecked) is None


def test_a_checked_constructor_refuses_a_value_out_of_range_with_its_class_and_argument():
    with pytest.raises(ValueError, match=r"^Base: rate: got -1.0, expected a number >= 0$"):
        Base(rate=-1.0)
    with pytest.raises(ValueError, match=r"^Base: width: got 2.0, expected an integer >= 1$"):
        Base(width=2.0)
    with pytest.raises(ValueError, match=r"^Base: flag: got 1, expected true or false$"):
        Base(flag=1)
    assert Base(rate=np.float64(0.5), width=np.int64(3), name="any string").rate == 0.5


def test_subclasses_and_forwarded_keywords_are_checked_by_the_constructor_that_declares_them():
    with pytest.raises(ValueError, match="Child: share: got 2, expected a number in"):
        Child(share=2)
    with pytest.raises(ValueError, match="Base: rate: got -3"):
        Child(rate=-3)
    with pytest.raises(ValueError, match="Holder: rate: got -3"):  # Holder keeps them for later: refused now
        Holder(rate=-3)
    with pytest.raises(ValueError, match="Holder: mode: got 'c', expected one of 'a', 'b'"):
        Holder(mode="c")
    assert set(parameter_rules(Child)) == {"share", "rate", "width", "flag"}
    assert set(parameter_rules(Holder)) == {"mode", "rate", "width", "flag"}


def test_hydra_lists_are_checked_as_lists():
    with pytest.raises(ValueError, match=r"hidden: got \[16, 0\], expected a list, each element an integer >= 1"):
        FusedTD3BC(observation_dim=3, context_dim=2, action_dim=2, hidden=OmegaConf.create([16, 0]))


def test_checking_keeps_the_signature():
    assert list(inspect.signature(Child).parameters) == ["share", "base"]
    assert inspect.signature(FusedTD3BC).parameters["lr"].default == 1e-4
    assert FusedTD3BC.__init__.__name__ == "__init__"


def test_the_shipped_stages_and_methods_declare_their_settings():
    assert parameter_rules(CDS)["percentile"] == Rule(float, low=0, high=100)
    assert parameter_rules(CDS)["critic_lr"] == Rule(float, low=0, above_low=True)  # from FusedCQL
    assert parameter_rules(EmbeddingStage)["sr_weight"] == parameter_rules(EmbeddingLearner)["sr_weight"]


def targets_in(node):
    if isinstance(node, dict):
        yield from [node["_target_"]] if "_target_" in node else []
        for value in node.values():
            yield from targets_in(value)


def test_every_shipped_target_resolves_its_annotations():
    targets = {t for path in config_dir().rglob("*.yaml") for t in targets_in(yaml.safe_load(path.read_text()))}
    assert len(targets) >= 15
    for target in targets:
        target_rules(get_object(target))  # raises TypeError for an annotation that does not resolve


def test_an_annotation_that_does_not_resolve_names_its_parameter():
    namespace = {}
    exec("from __future__ import annotations\nfrom srtd_torchrl.settings import checked\n"
         "@checked\nclass Odd:\n    def __init__(self, *, part: Missing = None):\n        pass\n", namespace)
    with pytest.raises(TypeError, match="Odd.__init__: part: annotation 'Missing' does not resolve"):
        namespace["Odd"]()


def own_target_nodes(node):
    """``(target, node)`` for every checked ``_target_`` (this package's, not TorchRL's) in a loaded YAML file."""
    if isinstance(node, dict):
        if "_target_" in node and hasattr(get_object(node["_target_"]).__init__, "__checked__"):
            yield get_object(node["_target_"]), node
        for value in node.values():
            yield from own_target_nodes(value)


def test_the_yaml_shows_each_setting_at_its_constructors_default():
    # The YAML repeats a value so that `--cfg job` and a sweep see it; the signature is its source.
    for path in config_dir().rglob("*.yaml"):
        for target, node in own_target_nodes(yaml.safe_load(path.read_text())):
            parameters = dict(inspect.signature(target).parameters)
            for forward in getattr(target, "__checked_forwards__", ()):
                parameters = {**inspect.signature(forward).parameters, **parameters}
            for key, value in node.items():
                if key.startswith("_") or isinstance(value, dict) or str(value).startswith("${"):
                    continue
                default = parameters[key].default
                assert value == (list(default) if isinstance(default, tuple) else default), (path, key)
