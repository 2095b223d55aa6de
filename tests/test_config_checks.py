"""Config values are checked by type and range before any work, with the file, key and expectation."""

import functools
import inspect
import math

import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from data_collection.collect import run_collection
from srtd_torchrl.config import CONFIG_MODULE, config_dir
from srtd_torchrl.config_checks import (
    COLLECT_SETTINGS,
    TORCHRL_RULES,
    TRAIN_SETTINGS,
    Setting,
    check_settings,
    target_settings,
)
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.settings import Rule
from srtd_torchrl.train import prepare
from tests.train_fixtures import train_cfg

METHODS = sorted(p.stem for p in (config_dir() / "method").glob("*.yaml"))
SCALES = sorted(p.stem for p in (config_dir() / "scale").glob("*.yaml"))
DATASETS = sorted(p.stem for p in (config_dir() / "dataset").glob("*.yaml"))
ENVS = sorted(p.stem for p in (config_dir() / "env").glob("*.yaml"))
# Leaves no setting covers, on purpose: SB3 takes train_freq as an int or an (int, unit) pair and checks it
# itself; a mix's counts are checked by MixSpec, against the mix's rules.
UNCHECKED = {"scale.sac.hyperparameters.train_freq", "dataset.counts.MR", "dataset.counts.RP", "dataset.counts.ME",
             "dataset.counts.MIX-EPI"}


def composed(name, *overrides):
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        return compose(name, overrides=list(overrides))


@functools.cache
def every_train_config():
    """``srtd-run``'s config (train's and collect's keys) with each option of each group in turn."""
    options = [("method", METHODS), ("scale", SCALES), ("env", ENVS), ("dataset", DATASETS)]
    return [composed("run", f"{group}={name}") for group, names in options for name in names]


def leaves(node, prefix=""):
    """``{dotted key: value}`` of a plain config's scalar and list leaves."""
    out = {}
    for key, value in node.items():
        if isinstance(value, dict):
            out.update(leaves(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def every_setting(cfg):
    """The app's rows and the settings of the config's ``_target_`` nodes."""
    return [*COLLECT_SETTINGS, *TRAIN_SETTINGS, *target_settings(cfg)]


def covers(setting, key):
    parent, _, last = setting.key.rpartition(".")
    return setting.key == key or (last == "*" and key.rpartition(".")[0] == parent)


def test_every_shipped_method_scale_and_env_passes_its_checks():
    for cfg in every_train_config():
        check_settings(cfg, COLLECT_SETTINGS + TRAIN_SETTINGS, root="conf/run.yaml")
    for scale in SCALES:
        check_settings(composed("collect", f"scale={scale}"), COLLECT_SETTINGS, root="conf/collect.yaml")


def test_every_setting_names_a_key_that_some_shipped_config_has():
    keys = set()
    for cfg in every_train_config():
        keys |= set(leaves(OmegaConf.to_container(cfg, resolve=True)))
    for setting in COLLECT_SETTINGS + TRAIN_SETTINGS:
        assert any(covers(setting, key) for key in keys), setting.key


def test_every_torchrl_rule_names_a_parameter_of_its_loss():
    for loss, rules in TORCHRL_RULES.items():
        assert set(rules) <= set(inspect.signature(loss).parameters), loss


def test_every_numeric_or_boolean_setting_of_the_shipped_configs_is_checked():
    unchecked = set()
    for cfg in every_train_config():
        for key, value in leaves(OmegaConf.to_container(cfg, resolve=True)).items():
            numeric = isinstance(value, (int, float)) or (isinstance(value, list) and value
                                                          and all(isinstance(v, (int, float)) for v in value))
            hydra_key = key.rpartition(".")[2].startswith("_")  # _partial_: Hydra's own
            if numeric and not hydra_key and not any(covers(s, key) for s in every_setting(cfg)):
                unchecked.add(key)
    assert unchecked == UNCHECKED


@pytest.mark.parametrize(("overrides", "message"), [
    (["method.agent.loss.alpha=abc"], "conf/method/td3bc.yaml: agent.loss.alpha: got 'abc', expected a number >= 0"),
    (["method.agent.loss.alpha=-1"], "conf/method/td3bc.yaml: agent.loss.alpha: got -1, expected a number >= 0"),
    (["method.agent.loss.alpha=nan"], "conf/method/td3bc.yaml: agent.loss.alpha: got nan, expected a number >= 0"),
    (["seed=-3"], "conf/train.yaml: seed: got -3, expected an integer >= 0"),
    (["flush_denormal=yes"], "conf/train.yaml: flush_denormal: got 'yes', expected true or false"),
    (["scale.train.batch_size=-1"], "conf/scale/smoke.yaml: train.batch_size: got -1, expected an integer >= 1"),
    (["scale.train.updates.default=1.5"],
     "conf/scale/smoke.yaml: train.updates.default: got 1.5, expected an integer >= 0"),
    (["method=srtd", "method.agent.hidden=[16,0]"],
     "conf/method/srtd.yaml: agent.hidden: got [16, 0], expected a list, each element an integer >= 1"),
    (["method=cql", "method.agent.tau=0"], "conf/method/cql.yaml: agent.tau: got 0, expected a number in (0, 1]"),
    (["method=cql", "method.agent.loss.num_random=true"],
     "conf/method/cql.yaml: agent.loss.num_random: got True, expected an integer >= 1"),
    (["method=srtd_id", "method.stages.imaginary.amount=2"],
     "conf/method/srtd_id.yaml: stages.imaginary.amount: got 2, expected a number in (0, 1]"),
    (["method=srtd", "method.stages.embedding.kernel=gauss"],
     "conf/method/srtd.yaml: stages.embedding.kernel: got 'gauss', expected one of 'imq', 'rbf'"),
    (["method=srtd_id", "method.stages.imaginary.mode=real"],  # was reported only after the embedding pre-training
     "conf/method/srtd_id.yaml: stages.imaginary.mode: got 'real', expected one of 'paper', 'authors'"),
    (["method=td3bc_torchrl", "method.agent.loss.loss_function=huber"],
     "conf/method/td3bc_torchrl.yaml: agent.loss.loss_function: got 'huber', expected one of 'l2', 'l1', 'smooth_l1'"),
    (["method.agent.loss.bounds=[1]"],
     "conf/method/td3bc.yaml: agent.loss.bounds: got [1], expected a list of 2, each element a number"),
    (["env.reward_transform=sparse"],
     "conf/env/mt10.yaml: reward_transform: got 'sparse', expected one of 'raw', 'scaled', 'relative'"),
    (["method=srtd_hca", "scale.embedding.hca_steps=0"],  # reaches stages.quality.steps by interpolation: both are reported
     "conf/scale/smoke.yaml: embedding.hca_steps: got 0, expected an integer >= 1"),
])
def test_a_bad_training_value_fails_before_the_data_is_read(tmp_path, overrides, message):
    missing = tmp_path / "no-data"
    with pytest.raises(SrtdError) as raised:
        prepare(train_cfg(missing, *overrides), tmp_path / "run")
    assert str(raised.value) == message
    assert not missing.exists() and not (tmp_path / "run").exists()


def test_an_interpolated_value_is_checked_where_it_lands():
    cfg = composed("train", "method=srtd_hca", "method.stages.quality.steps=${seed}", "seed=0")
    with pytest.raises(SrtdError, match=r"^conf/method/srtd_hca.yaml: stages.quality.steps: got 0, expected an integer >= 1$"):
        check_settings(cfg, TRAIN_SETTINGS, root="conf/train.yaml")


@pytest.mark.parametrize(("override", "message"), [
    ("scale.scripted.noise_levels=[null,-0.5]",
     "noise_levels: got [None, -0.5], expected a list, each element null or a number >= 0"),
    ("scale.episodes.MR=0", "conf/scale/smoke.yaml: episodes.MR: got 0, expected an integer >= 1"),
    ("scale.sac.hyperparameters.gamma=1.5", "sac.hyperparameters.gamma: got 1.5, expected a number in [0, 1]"),
    ("env.max_episode_steps=0", "conf/env/mt10.yaml: max_episode_steps: got 0, expected an integer >= 1"),
])
def test_a_bad_collection_value_fails_before_anything_is_written(tmp_path, override, message):
    cfg = composed("collect", f"data_root={tmp_path / 'data'}", "behavior=scripted", "tasks=[reach-v3]", override)
    with pytest.raises(SrtdError) as raised:
        run_collection(cfg)
    assert str(raised.value).endswith(message)
    assert not (tmp_path / "data").exists()


def test_rules_accept_what_they_describe():
    assert Rule(float, low=0).holds(0) and Rule(float, low=0).holds(2.5)
    assert not Rule(float, low=0, above_low=True).holds(0.0)
    assert not Rule(int).holds(True) and not Rule(float).holds(False)
    assert not Rule(int).holds(2.0) and Rule(float).holds(2)
    assert not Rule(float).holds(math.inf) and not Rule(float).holds("1.0")
    assert Rule(bool).holds(False) and not Rule(bool).holds(0)
    assert Rule(float, each=True, nullable=True).holds([None, 1.0])
    assert not Rule(float, each=True).holds([None]) and not Rule(int, each=True).holds(3)
    assert not Rule(int, high=5).holds(6) and Rule(int, high=5).expected() == "an integer <= 5"


def test_a_users_target_is_checked_by_its_own_signature(tmp_path):
    cfg = composed("train", "method=srtd", "+method.stages.own._target_=tests.settings_target.Threshold",
                   "+method.stages.own.level=1.5")
    with pytest.raises(SrtdError, match=r"^conf/method/srtd.yaml: stages.own.level: got 1.5, expected a number in \[0, 1\]$"):
        check_settings(cfg, TRAIN_SETTINGS, root="conf/train.yaml")
    unknown = composed("train", "+method.stages.own._target_=no_such_module.Stage", "+method.stages.own.level=2")
    check_settings(unknown, TRAIN_SETTINGS, root="conf/train.yaml")  # instantiating it reports the missing module


def test_a_subclass_of_a_torchrl_loss_keeps_its_rules():
    cfg = composed("train", "method=pcgrad_torchrl", "method.agent.loss.alpha=-2")
    with pytest.raises(SrtdError, match="agent.loss.alpha: got -2, expected a number >= 0"):
        check_settings(cfg, TRAIN_SETTINGS, root="conf/train.yaml")
    assert Setting("method.agent.loss.alpha", Rule(float, low=0)) in list(target_settings(cfg))


def test_a_key_the_config_lacks_is_not_checked():
    check_settings(OmegaConf.create({"method": {"name": "x"}}), TRAIN_SETTINGS, root="conf/train.yaml")


def test_an_expert_threshold_above_one_is_allowed_to_mean_never():
    cfg = composed("collect", "scale.scripted.expert_success=1.1", "scale.sac.expert_success=2")
    check_settings(cfg, COLLECT_SETTINGS, root="conf/collect.yaml")
