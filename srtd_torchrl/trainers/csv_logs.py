"""Keep CSV logs in step with a resumed run: rows logged after the checkpoint are dropped."""

from __future__ import annotations

import os
from pathlib import Path


def trim_csv_scalars(log_dir: Path, *, last_step: int) -> None:
    """In every ``scalars/*.csv`` of TorchRL's ``CSVLogger`` under ``log_dir``, drop rows past ``last_step``.

    The killed run may have logged a few steps after its last checkpoint; the resumed run logs
    them again, so without this they would appear twice.
    """
    for path in (log_dir / "scalars").rglob("*.csv"):
        rows = path.read_text().splitlines()
        kept = [row for row in rows if row and int(float(row.split(",", 1)[0])) <= last_step]
        if len(kept) != len(rows):
            tmp = path.with_name(f".{path.name}.tmp")
            tmp.write_text("".join(f"{row}\n" for row in kept))
            os.replace(tmp, path)
