"""Where the Hydra config tree lives once installed, and reading its entries outside Hydra.

``conf/`` of the checkout is installed as the package ``srtd_torchrl.conf``; the Hydra apps
use ``config_path="pkg://srtd_torchrl.conf"``, so they work from any folder.

Example:
    >>> named_mix("mr5_rp3_me2").label
    'MR 5, RP 3, ME 2'
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from omegaconf import OmegaConf

from srtd_torchrl.data.mix import MixSpec
from srtd_torchrl.errors import MixError

CONFIG_MODULE = "srtd_torchrl.conf"
HYDRA_CONFIG_PATH = f"pkg://{CONFIG_MODULE}"


def config_dir() -> Path:
    """The installed config tree."""
    return Path(str(resources.files(CONFIG_MODULE)))


def available_mixes() -> tuple[str, ...]:
    """Names of the mixes in ``conf/dataset/``."""
    return tuple(sorted(p.stem for p in (config_dir() / "dataset").glob("*.yaml")))


def named_mix(name: str) -> MixSpec:
    """The mix ``conf/dataset/<name>.yaml``."""
    path = config_dir() / "dataset" / f"{name}.yaml"
    if not path.is_file():
        raise MixError("conf/dataset", "name", f"no mix {name!r}, expected one of {list(available_mixes())}")
    cfg = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    return MixSpec.from_config(cfg, source=f"conf/dataset/{name}.yaml")
