"""Where the Hydra config tree lives once installed.

``conf/`` of the checkout is installed as the package ``srtd_torchrl.conf``; the Hydra apps
use ``config_path="pkg://srtd_torchrl.conf"``, so they work from any folder.

Example:
    >>> (config_dir() / "train.yaml").is_file()
    True
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

CONFIG_MODULE = "srtd_torchrl.conf"
HYDRA_CONFIG_PATH = f"pkg://{CONFIG_MODULE}"


def config_dir() -> Path:
    """The installed config tree."""
    return Path(str(resources.files(CONFIG_MODULE)))
