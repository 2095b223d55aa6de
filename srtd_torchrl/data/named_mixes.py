"""The mixes of ``conf/dataset/``, read outside Hydra (by name, as ``dataset=<name>`` picks them).

Example:
    >>> named_mix("mr5_rp3_me2").label
    'MR 5, RP 3, ME 2'
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from omegaconf import OmegaConf

from srtd_torchrl.config import config_dir
from srtd_torchrl.data.mix import MixSpec
from srtd_torchrl.errors import MixError


def available_mixes() -> tuple[str, ...]:
    """Names of the mixes in ``conf/dataset/``."""
    return tuple(sorted(p.stem for p in (config_dir() / "dataset").glob("*.yaml")))


def mix_source(name: str) -> str:
    """Where errors about the mix ``name`` point: ``conf/dataset/<name>.yaml``."""
    return f"conf/dataset/{name}.yaml"


def named_mix(name: str) -> MixSpec:
    """The mix ``conf/dataset/<name>.yaml``."""
    path = config_dir() / "dataset" / f"{name}.yaml"
    if not path.is_file():
        raise MixError("conf/dataset", "name", f"no mix {name!r}, expected one of {list(available_mixes())}")
    return MixSpec.from_config(OmegaConf.to_container(OmegaConf.load(path), resolve=True), source=mix_source(name))


def composed_mix(dataset: Mapping[str, Any]) -> MixSpec:
    """The mix of a composed config's ``dataset`` group (``dataset=<name>`` with its overrides)."""
    return MixSpec.from_config(dataset, source=mix_source(str(dataset.get("name"))))
