"""A run folder knows what it is: ``run.json`` records the settings that define its run.

``srtd-train`` resumes a run folder from its checkpoints, so a rerun into the folder must be the
same run. The first session writes ``run.json`` before any stage writes anything: the run's
identity (every resolved setting of the config but those in :data:`NOT_IDENTITY`: the update
budget, logging, checkpoint cadence, where the store lives, the threads, the embedding's row blocks,
the zero-shot evaluation, the stage cache), the files Hydra wrote into ``.hydra/`` for its last
accepted session, the mix's datasets (task, quality, behaviour source, checksum: the same settings
over a recollected store are another run), and one line per session. A later session with other
settings or other data is refused
before any work, naming each key that differs with both values, and ``.hydra/``, which Hydra has
already overwritten by then, is written back as it was.
A larger update budget trains a finished run further; each session's budget is in ``sessions``.

Example:
    >>> from omegaconf import OmegaConf
    >>> cfg = OmegaConf.create({"seed": 0, "scale": {"train": {"batch_size": 32, "updates": {"default": 10}}}})
    >>> run_identity(cfg)
    {'scale.train.batch_size': 32, 'seed': 0}
    >>> differences({"seed": 0, "scale.train.batch_size": 32}, {"seed": 1, "scale.train.batch_size": 32})
    ['seed: was 0, now 1']
"""

from __future__ import annotations

import datetime
import json
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from srtd_torchrl.atomic import temporary_sibling, write_json_atomic
from srtd_torchrl.errors import SrtdError

RUN_FILE = "run.json"
# keys (and the keys under them) that a resumed run may change
NOT_IDENTITY = ("scale.train.updates", "scale.train.log_every", "scale.train.checkpoint_every",
                "scale.embedding.log_every", "scale.embedding.checkpoint_every", "logger", "data_root", "threads",
                # how the products run, as `threads`: the rounding, not the run
                "method.stages.embedding.row_blocks", "method.agent.row_blocks", "method.agent.hand_gradients",
                "method.agent.loss.chunk_rows", "zero_shot", "stage_cache")
STARTED_WORK = ("checkpoint.pt", "embedding")  # what a run folder holds once a session has trained in it


def flat_settings(settings: DictConfig | dict[str, Any], *, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """Every resolved leaf of ``settings`` as ``dotted.key: value``, less the keys in ``skip`` (and under them)."""
    flat: dict[str, Any] = {}

    def walk(node: Any, prefix: str) -> None:
        if any(prefix == key or prefix.startswith(key + ".") for key in skip):
            return
        if isinstance(node, dict) and node:
            for name, value in node.items():
                walk(value, f"{prefix}.{name}" if prefix else str(name))
        else:
            flat[prefix] = node

    walk(OmegaConf.to_container(settings, resolve=True) if isinstance(settings, DictConfig) else settings, "")
    return dict(sorted(flat.items()))


# a setting that runs and collections recorded before it existed ran with this value
ADDED_LATER = {"env.configurations": "mt1", "scale.scripted.noise_correlation": 0.0,
               "method.stages.embedding.precision": "fp32",
               "method.elite_fraction": 0.2}  # used by no conditioning before it existed: today's default
EARLIER_VALUES = {"scale.train.normalize_observations": {False: "none"}}  # a value an earlier version wrote, now


# where the keys of a method config written before it had an agent and stages went (prefix -> prefix)
MOVED_TO_STAGES = {"method.n": "method.stages.embedding.n", "method.embedding.": "method.stages.embedding.",
                   "method.quality.": "method.stages.quality.", "method.hca.": "method.stages.quality.",
                   "method.imaginary.": "method.stages.imaginary."}
STAGE_TARGETS = {"embedding": "srtd_torchrl.stages.EmbeddingStage",
                 "imaginary": "srtd_torchrl.stages.ImaginaryDemonstrations",
                 "task_rewards": "srtd_torchrl.stages.TaskRewards"}
QUALITY_TARGETS = {"episode_return": "srtd_torchrl.stages.EpisodeReturnQuality",
                   "hca": "srtd_torchrl.stages.HindsightQuality"}


def method_in_stages(recorded: dict[str, Any]) -> dict[str, Any]:
    """A run identity written before ``method.agent`` and ``method.stages`` existed, in today's keys: the
    pipeline's keys under their stage (with the stage's ``_target_``), every other key under ``agent``."""
    if "method._target_" not in recorded:  # today's keys already, or no method at all (a collection)
        return recorded
    upgraded: dict[str, Any] = {}
    for key, value in recorded.items():
        if not key.startswith("method.") or key in ("method.name", "method.conditioning"):
            upgraded[key] = value
        elif key == "method.relabel":
            if value:
                upgraded["method.stages.task_rewards._target_"] = STAGE_TARGETS["task_rewards"]
        elif key == "method.quality.estimate":
            upgraded["method.stages.quality._target_"] = QUALITY_TARGETS.get(value, value)
        elif key == "method.imaginary" and value is None:  # SRTD's "no imagined transitions"
            continue
        else:
            old = next((prefix for prefix in MOVED_TO_STAGES if key == prefix or key.startswith(prefix)), None)
            upgraded[MOVED_TO_STAGES[old] + key[len(old):] if old else "method.agent." + key[len("method."):]] = value
    for stage, target in STAGE_TARGETS.items():
        if any(key.startswith(f"method.stages.{stage}.") for key in upgraded):
            upgraded.setdefault(f"method.stages.{stage}._target_", target)
    if not any(key.startswith("method.stages.") for key in upgraded):
        upgraded["method.stages"] = {}
    return dict(sorted(upgraded.items()))


def in_todays_terms(recorded: dict[str, Any], current: dict[str, Any]) -> dict[str, Any]:
    """``recorded`` settings (a run's or a collection's) as this version writes them: the method's keys moved
    to its agent and stages (:func:`method_in_stages`), the :data:`NOT_IDENTITY` ones left out,
    :data:`EARLIER_VALUES` renamed, and the :data:`ADDED_LATER` settings that ``current`` has filled in
    with what was used before them."""
    recorded = flat_settings(method_in_stages(recorded), skip=NOT_IDENTITY)  # as an earlier version kept some
    upgraded = {key: value for key, value in ADDED_LATER.items() if key in current and key not in recorded}
    for key, value in recorded.items():
        renamed = EARLIER_VALUES.get(key, {})
        upgraded[key] = renamed.get(value, value) if isinstance(value, bool | str | int | float) else value
    return upgraded


def run_identity(cfg: DictConfig) -> dict[str, Any]:
    """The settings that define a training run: :func:`flat_settings` of ``cfg`` less :data:`NOT_IDENTITY`."""
    return flat_settings(cfg, skip=NOT_IDENTITY)


def differences(recorded: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """``key: was X, now Y`` for every key whose value differs (or that only one side has)."""
    absent = "(absent)"
    keys = sorted(recorded.keys() | current.keys())
    return [f"{key}: was {recorded.get(key, absent)!r}, now {current.get(key, absent)!r}"
            for key in keys if recorded.get(key, absent) != current.get(key, absent)]


def config_differences(recorded: dict[str, Any], cfg: DictConfig) -> list[str]:
    """How a run's recorded config (``results.json``'s ``config``, of any version) differs from the run ``cfg``
    defines, read in today's keys (:func:`in_todays_terms`): ``key: was X, now Y`` per differing setting."""
    identity = run_identity(cfg)
    return differences(in_todays_terms(flat_settings(recorded), identity), identity)


def claim_run(cfg: DictConfig, run_dir: Path, *, updates: int, data: list[dict[str, str]]) -> None:
    """Record this session in ``run_dir/run.json``, or refuse a folder that holds another run.

    ``data`` is the mix's :attr:`~srtd_torchrl.data.mix_data.MixData.fingerprint`: the run is also the datasets it
    trains on, so a session whose store holds other data under the same mix (``data_root`` is not part of the
    identity: the store may move) is refused. A ``run.json`` written before it recorded its data takes this
    session's.

    Raises :class:`~srtd_torchrl.errors.SrtdError` naming ``run.json`` when its settings or its data differ from
    this session's (``.hydra/`` is restored first), when the file is not one this package wrote, and when
    the folder holds a started run with no ``run.json`` (an earlier version's), whose settings are unknown.
    """
    path, identity = run_dir / RUN_FILE, run_identity(cfg)
    session = {"started": datetime.datetime.now().isoformat(timespec="seconds"), "updates": updates}
    if not path.exists():
        started = [name for name in STARTED_WORK if (run_dir / name).exists()]
        if started:
            raise SrtdError(path, None, f"missing, but {run_dir} holds a started run ({', '.join(started)}) whose "
                            "settings are unknown; resume it with the version that started it, or train into a "
                            "new folder (hydra.run.dir=...)")
        run_dir.mkdir(parents=True, exist_ok=True)
        write_json_atomic(path, {"identity": identity, "data": data, "hydra": _hydra_files(run_dir),
                                 "sessions": [session]})
        return
    record = _read(path)
    changed = differences(in_todays_terms(record["identity"], identity), identity)
    if changed:
        _restore_hydra_files(run_dir, record["hydra"])
        raise SrtdError(path, None, "this folder holds a run of other settings (" + "; ".join(changed) + "); "
                        "resume it with its own settings, or train into a new folder (hydra.run.dir=...)")
    other_data = data_differences(record.get("data", data), data)
    if other_data:
        _restore_hydra_files(run_dir, record["hydra"])
        raise SrtdError(path, "data", "this folder's run trained on other datasets (" + "; ".join(other_data) + "); "
                        "resume it on its own data (data_root=...), or train into a new folder (hydra.run.dir=...)")
    write_json_atomic(path, {**record, "data": data, "hydra": _hydra_files(run_dir),
                             "sessions": [*record["sessions"], session]})


def data_differences(recorded: list[dict[str, str]], current: list[dict[str, str]]) -> list[str]:
    """``task quality: was X, now Y`` for each dataset of a mix fingerprint that differs, in the mix's order.

    Example:
        >>> was = [{"task": "reach-v3", "quality": "RP", "behavior_source": "scripted", "checksum": "sha256:ab"}]
        >>> data_differences(was, [{**was[0], "behavior_source": "sac", "checksum": "sha256:cd"}])
        ['reach-v3 RP: was scripted data sha256:ab, now sac data sha256:cd']
    """
    def name(entry: dict[str, str] | None) -> str:
        return "(absent)" if entry is None else f"{entry['behavior_source']} data {entry['checksum']}"

    changed = []
    for k in range(max(len(recorded), len(current))):
        was, now = (entries[k] if k < len(entries) else None for entries in (recorded, current))
        if was != now:
            where = was or now
            changed.append(f"{where['task']} {where['quality']}: was {name(was)}, now {name(now)}")
    return changed


def _read(path: Path) -> dict[str, Any]:
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise SrtdError(path, None, f"unreadable ({err}); it records which run this folder holds") from None
    shapes = {"identity": dict, "hydra": dict, "sessions": list}
    if not isinstance(record, dict) or any(not isinstance(record.get(k), t) for k, t in shapes.items()):
        raise SrtdError(path, None, f"expected an object with {', '.join(shapes)}; it is not one srtd-train wrote")
    return record


def _hydra_files(run_dir: Path) -> dict[str, str]:
    """The text of each file Hydra wrote into ``run_dir/.hydra/`` (none when the run was started from Python)."""
    folder = run_dir / ".hydra"
    return {p.name: p.read_text() for p in sorted(folder.glob("*.yaml"))} if folder.is_dir() else {}


def _restore_hydra_files(run_dir: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        target = run_dir / ".hydra" / name
        tmp = temporary_sibling(target)
        tmp.write_text(text)
        tmp.replace(target)
