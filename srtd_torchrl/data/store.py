"""The dataset store: ``<data_root>/<suite>/<task>/<quality>/``, one dataset per folder.

Example:
    >>> import tempfile
    >>> root = tempfile.TemporaryDirectory()
    >>> store = DatasetStore(root.name)
    >>> store.path("mt10", "reach-v3", "MR").parts[-3:]
    ('mt10', 'reach-v3', 'MR')
    >>> store.entries()
    []
    >>> root.cleanup()
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tensordict import TensorDictBase

from srtd_torchrl.data.dataset import TEMP_MARK, Dataset, load_dataset, write_dataset
from srtd_torchrl.data.format import DATASET_JSON, QUALITIES
from srtd_torchrl.data.metadata import DatasetMetadata, read_metadata
from srtd_torchrl.errors import DatasetError


@dataclass(frozen=True)
class StoreEntry:
    """One folder of the store: where it is, its metadata when readable, and its problem if any."""

    suite: str
    task: str
    quality: str
    path: Path
    metadata: DatasetMetadata | None
    problem: str | None


class DatasetStore:
    """Datasets laid out as ``<root>/<suite>/<task>/<quality>/``.

    Args:
        root: the data root; created on first write.
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise DatasetError(self.root, "data_root", "is a file, expected a folder")

    def path(self, suite: str, task: str, quality: str) -> Path:
        """Folder of the dataset of ``task`` at ``quality`` in ``suite``."""
        if quality not in QUALITIES:
            raise DatasetError(self.root, "quality", f"got {quality!r}, expected one of {QUALITIES}")
        return self.root / suite / task / quality

    def exists(self, suite: str, task: str, quality: str) -> bool:
        """Whether a finished dataset (one with ``dataset.json``) is there; does not validate it."""
        return (self.path(suite, task, quality) / DATASET_JSON).is_file()

    def load(self, suite: str, task: str, quality: str, *, verify_checksum: bool = True) -> Dataset:
        """Load and validate one dataset, checking it is the one its folder names."""
        dataset = load_dataset(self.path(suite, task, quality), verify_checksum=verify_checksum)
        meta = dataset.metadata
        for key, want in (("suite", suite), ("task", task), ("quality", quality)):
            if getattr(meta, key) != want:
                raise DatasetError(
                    dataset.path / DATASET_JSON, key, f"says {getattr(meta, key)!r}, its folder says {want!r}"
                )
        return dataset

    def write(
        self, episodes: Sequence[TensorDictBase], metadata: DatasetMetadata, *, overwrite: bool = False
    ) -> Dataset:
        """Write a dataset to the folder its metadata names."""
        path = self.path(metadata.suite, metadata.task, metadata.quality)
        return write_dataset(path, episodes, metadata, overwrite=overwrite)

    def is_store(self) -> bool:
        """Whether the root holds a folder named after a registered suite (the store's first level)."""
        return self.root.is_dir() and any((self.root / suite).is_dir() for suite in _suites())

    def entries(self, *, verify: bool = False) -> list[StoreEntry]:
        """Every dataset folder in the store (``<suite>/<task>/<quality>`` under a registered suite), sorted;
        ``verify`` loads and checks each fully."""
        found = []
        if not self.root.is_dir():
            return found
        suites = _suites()
        for quality_dir in sorted(self.root.glob("*/*/*")):
            if not quality_dir.is_dir() or any(p.startswith(".") for p in quality_dir.parts[-3:]):
                continue
            if quality_dir.parts[-3] not in suites:  # not a store's folder (a parent of stores, say)
                continue
            suite, task, quality = quality_dir.parts[-3:]
            meta, problem = None, None
            try:
                meta = read_metadata(quality_dir / DATASET_JSON)
                if verify:
                    self.load(suite, task, quality)
            except DatasetError as err:
                problem = str(err)
            found.append(StoreEntry(suite, task, quality, quality_dir, meta, problem))
        return found

    def unfinished(self) -> list[Path]:
        """Temporary folders left by interrupted writes (never loaded; safe to delete)."""
        return sorted(p for p in self.root.glob(f"*/*/.*{TEMP_MARK}*")) if self.root.is_dir() else []


def stores_under(folder: str | Path, *, depth: int = 3) -> list[DatasetStore]:
    """The stores at ``folder`` or up to ``depth`` levels below it (``data`` holds ``data/quickstart``, say)."""
    folder = Path(folder)
    candidates = [folder, *(p for level in range(1, depth + 1) for p in sorted(folder.glob("/".join(["*"] * level)))
                            if p.is_dir() and not any(part.startswith(".") for part in p.relative_to(folder).parts))]
    stores = [DatasetStore(p) for p in candidates if DatasetStore(p).is_store()]
    return [s for s in stores if not any(s.root != o.root and o.root in s.root.parents for o in stores)]


def _criteria(extra: dict) -> str:
    """Whether srtd-collect met its medium and expert criteria, or used a stand-in (``-``: not recorded)."""
    recorded = {name: extra[name].get("met") for name in ("medium", "expert") if isinstance(extra.get(name), dict)}
    if not recorded:
        return "-"
    unmet = [name for name, met in recorded.items() if not met]
    return "met" if not unmet else "+".join(unmet) + " stand-in"


def _suites() -> tuple[str, ...]:
    from srtd_torchrl.envs import available_suites  # at call time: suites a user registers count too

    return available_suites()


def format_listing(entries: Sequence[StoreEntry]) -> str:
    """A plain-text table of store entries: counts, source and behaviour-policy quality."""
    header = ("suite", "task", "quality", "episodes", "transitions", "source", "policies", "success", "criteria",
              "status")
    rows = [header]
    for entry in entries:
        meta = entry.metadata
        if meta is None:
            rows.append((entry.suite, entry.task, entry.quality, "-", "-", "-", "-", "-", "-", entry.problem or ""))
            continue
        rates = [p.success_rate for p in meta.behavior_policies if p.success_rate is not None]
        success = f"{min(rates):.2f}-{max(rates):.2f}" if rates else "n/a"
        rows.append((
            entry.suite, entry.task, entry.quality, str(meta.num_episodes), str(meta.num_transitions),
            meta.behavior_source, str(len(meta.behavior_policies)), success, _criteria(meta.extra),
            entry.problem or "ok",
        ))
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip() for row in rows)
