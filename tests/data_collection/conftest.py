import pytest
from hydra import compose, initialize_config_module

from srtd_torchrl.config import CONFIG_MODULE


@pytest.fixture
def collect_cfg(tmp_path):
    """The real `collect` config at smoke scale, pointed at a fresh data root."""

    def make(*overrides: str):
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            return compose("collect", overrides=[f"data_root={tmp_path / 'data'}", *overrides])

    return make
