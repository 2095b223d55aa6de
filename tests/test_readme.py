"""The README's Python examples run as written (the training one on a small synthetic store, with fewer updates)."""

import re
import sys
import types
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module

from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.config_checks import TRAIN_SETTINGS, check_settings
from srtd_torchrl.errors import SrtdError
from tests.train_fixtures import synthetic_mt10_store

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_custom_loss_example_trains_and_evaluates(tmp_path, monkeypatch, capsys):
    (example,) = [b for b in python_blocks() if "class BCWeightedTD3" in b]
    monkeypatch.chdir(tmp_path)
    synthetic_mt10_store(tmp_path / "data", mix="me10")
    example = example.replace("UPDATES = 1_000", "UPDATES = 4")
    example = example.replace("batch_size=256", "batch_size=32").replace("episodes_per_task=2", "episodes_per_task=1")
    exec(compile(example, str(README), "exec"), {"__name__": "readme"})
    assert "mean" in capsys.readouterr().out
    assert (tmp_path / "runs" / "custom" / "checkpoint.pt").exists()


def test_the_settings_example_refuses_what_the_readme_says(monkeypatch):
    (example,) = [b for b in python_blocks() if "class Subsample" in b]
    package = types.ModuleType("my_package")
    exec(compile(example, str(README), "exec"), package.__dict__)
    monkeypatch.setitem(sys.modules, "my_package", package)
    (command,) = re.findall(r"`srtd-train (\+method\.stages\.sub\._target_=\S+ \+method\.stages\.sub\.keep=2)`",
                            README.read_text())
    (message,) = re.findall(r"stops with `(conf/method/td3bc\.yaml: stages\.sub\.keep: [^`]+)`", README.read_text())
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose("train", overrides=command.split())
    with pytest.raises(SrtdError) as raised:
        check_settings(cfg, TRAIN_SETTINGS, root="conf/train.yaml")
    assert str(raised.value) == message
    with pytest.raises(ValueError, match="Subsample: order: got 'last'"):
        package.Subsample(order="last")
