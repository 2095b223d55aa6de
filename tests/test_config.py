"""The real config tree composes group by group (later stages add primary configs)."""

import pytest
from hydra import compose, initialize_config_module

from srtd_torchrl.config import CONFIG_MODULE, config_dir
from srtd_torchrl.envs import available_suites


def group_options(group):
    return sorted(p.stem for p in (config_dir() / group).glob("*.yaml"))


@pytest.mark.parametrize("group", ["env", "dataset", "scale", "logger"])
def test_every_option_of_every_group_composes(group):
    options = group_options(group)
    assert options
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        for option in options:
            cfg = compose(overrides=[f"+{group}={option}"])
            assert cfg[group], option


@pytest.mark.parametrize("launcher", ["local_parallel", "slurm"])
def test_launcher_configs_compose(launcher):
    if launcher == "slurm":
        pytest.importorskip("hydra_plugins.hydra_submitit_launcher", reason="needs the `cluster` extra")
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose("collect", overrides=[f"hydra/launcher={launcher}"], return_hydra_config=True)
    assert cfg.hydra.launcher._target_.startswith("hydra_plugins.")


def test_env_options_name_registered_suites():
    assert set(group_options("env")) <= set(available_suites())


def _keys(node, prefix=""):
    return {prefix + k for k in node} | {
        key for k in node if hasattr(node[k], "keys") and k not in ("episodes", "updates") for key in _keys(node[k], f"{prefix}{k}.")
    }


def test_scales_share_their_keys_and_paper_sizes_follow_the_authors_code():
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        scales = {name: compose(overrides=[f"+scale={name}"]).scale for name in ("paper", "small", "smoke")}
    assert {frozenset(_keys(s)) for s in scales.values()} == {frozenset(_keys(scales["paper"]))}
    assert scales["paper"].sac.total_steps == 1_000_000
    assert dict(scales["paper"].episodes) == {"MR": 150, "RP": 100, "ME": 50, "MIX-EPI": 100}
    assert scales["paper"].embedding.epochs == 300 and scales["paper"].embedding.batch_size == 2048


def test_srtd_run_takes_every_key_and_override_of_srtd_train():
    overrides = ["dataset=me10", "method=cql", "device=auto", "seed=3"]
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        train = compose("train", overrides=overrides)
        run = compose("run", overrides=overrides)
    assert set(train) <= set(run) and set(run) - set(train) == {"behavior", "collect_seed"}
    assert all(run[key] == train[key] for key in train)


def test_the_quickstart_is_td3bc_on_scripted_me_data_at_its_cpu_alpha():
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose("run", overrides=["+experiment=quickstart"])
        paper = compose("run", overrides=["method=td3bc"])
    assert (cfg.method.name, cfg.dataset.name, cfg.scale.name, cfg.behavior) == ("td3bc", "me10", "small", "scripted")
    assert cfg.method.agent.loss.alpha == 0.25 and paper.method.agent.loss.alpha == 2.5
    assert cfg.scale.train.updates.default == 10000 and cfg.data_root == "data/quickstart"
