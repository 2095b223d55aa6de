"""Build a method's stages from its config, check that they fit together, and run them in order.

Example:
    >>> from omegaconf import OmegaConf
    >>> method = OmegaConf.create({"name": "td3bc", "conditioning": "one_hot", "stages": {}})
    >>> build_stages(method)
    {}
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.errors import InstantiationException
from omegaconf import DictConfig

from srtd_torchrl.conditioning import EMBEDDING_CONDITIONINGS
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.stages.base import Stage, StageContext


def build_stages(method: DictConfig) -> dict[str, Stage]:
    """Instantiate ``method.stages`` (key -> ``_target_``ed config), in order, and check them (:func:`check_stages`)."""
    where = f"conf/method/{method.name}.yaml"
    stages = {}
    for key, spec in (method.get("stages") or {}).items():
        try:
            stage = hydra.utils.instantiate(spec, _convert_="all")
        except InstantiationException as err:
            if isinstance(err.__cause__, ValueError | TypeError):  # a setting the stage refused, or one it lacks
                raise SrtdError(where, f"stages.{key}", str(err.__cause__)) from None
            raise
        if not isinstance(stage, Stage):
            raise SrtdError(where, f"stages.{key}._target_", f"got {type(stage).__name__}, expected a "
                            "srtd_torchrl.stages.Stage subclass")
        stages[str(key)] = stage
    check_stages(stages, conditioning=str(method.conditioning), where=where)
    return stages


def check_stages(stages: dict[str, Stage], *, conditioning: str, where: str) -> None:
    """Each stage's needs are provided by the stages before it, and the method's conditioning suits every stage."""
    provided: set[str] = set()
    for key, stage in stages.items():
        missing = sorted(stage.needs - provided)
        if missing:
            raise SrtdError(where, f"stages.{key}", f"needs {missing}, which no stage before it provides "
                            f"(stages in order: {list(stages)})")
        if stage.conditionings is not None and conditioning not in stage.conditionings:
            raise SrtdError(where, "conditioning", f"got {conditioning!r}, but stage {key!r} expects one of "
                            f"{list(stage.conditionings)}")
        provided |= stage.provides
    if conditioning in EMBEDDING_CONDITIONINGS and "embedding" not in provided:
        raise SrtdError(where, "conditioning", f"got {conditioning!r}, which needs an embedding stage this method "
                        "lacks; expected 'one_hot' or 'one_hot_return_rank' (or use te, srtd, srtd_id, srtd_hca)")


def run_stages(stages: dict[str, Stage], context: StageContext, run_dir: Path, *, after_conditioning: bool) -> None:
    """Run the stages of one phase, in order, each in ``run_dir/<key>``."""
    for key, stage in stages.items():
        if stage.after_conditioning == after_conditioning:
            stage.run(context, run_dir / key)
