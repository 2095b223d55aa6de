"""The indoor maps of the drone suite, each generated from its own seed (identical on every machine).

All maps share a 20 m x 20 m room, 4 m high, and differ in their obstacles:

* ``complex``: rooms and corridors (interior walls with door gaps);
* ``gt``: gates (walls across the room, each with one opening);
* ``cloud``: a scattered cloud of box obstacles;
* ``pyramid``: stepped pyramids of stacked blocks.

Example:
    >>> m = build_map("gt")
    >>> len(m.boxes) > 4, m.is_free((0.0, 0.0, 2.0), margin=0.0) in (True, False)
    (True, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HALF = 10.0  # room half-width (m)
HEIGHT = 4.0  # room height (m)
MAP_SEEDS = {"complex": 11, "gt": 23, "cloud": 37, "pyramid": 41}
MAPS = tuple(MAP_SEEDS)

Box = tuple[tuple[float, float, float], tuple[float, float, float]]  # (centre, half-sizes)


@dataclass(frozen=True)
class DroneMap:
    """Obstacles of one map as axis-aligned boxes (the room's walls included)."""

    name: str
    boxes: tuple[Box, ...]

    def is_free(self, point: tuple[float, float, float], *, margin: float) -> bool:
        """Whether ``point`` is inside the room and at least ``margin`` from every box."""
        p = np.asarray(point)
        if np.any(np.abs(p[:2]) > HALF - margin) or not margin <= p[2] <= HEIGHT - margin:
            return False
        for centre, half in self.boxes:
            if np.all(np.abs(p - np.asarray(centre)) < np.asarray(half) + margin):
                return False
        return True

    def sample_free(self, rng: np.random.Generator, *, margin: float, z: tuple[float, float] = (1.0, 3.0)
                    ) -> np.ndarray:
        """A random free point (rejection sampling)."""
        for _ in range(10_000):
            point = np.array([rng.uniform(-HALF, HALF), rng.uniform(-HALF, HALF), rng.uniform(*z)])
            if self.is_free(tuple(point), margin=margin):
                return point
        raise RuntimeError(f"no free point found in map {self.name}")


def _room() -> list[Box]:
    t = 0.1
    return [
        ((0.0, HALF + t, HEIGHT / 2), (HALF + t, t, HEIGHT / 2)),
        ((0.0, -HALF - t, HEIGHT / 2), (HALF + t, t, HEIGHT / 2)),
        ((HALF + t, 0.0, HEIGHT / 2), (t, HALF + t, HEIGHT / 2)),
        ((-HALF - t, 0.0, HEIGHT / 2), (t, HALF + t, HEIGHT / 2)),
    ]


def _wall_with_gap(axis: int, at: float, gap_centre: float, gap: float, *, t: float = 0.15,
                   gap_z: tuple[float, float] | None = None) -> list[Box]:
    """A full-height wall across the room at ``axis == at`` with an opening of width ``gap``."""
    boxes = []
    low, high = gap_centre - gap / 2, gap_centre + gap / 2
    for start, end in ((-HALF, low), (high, HALF)):
        if end - start > 0.05:
            mid, half = (start + end) / 2, (end - start) / 2
            centre = (at, mid, HEIGHT / 2) if axis == 0 else (mid, at, HEIGHT / 2)
            size = (t, half, HEIGHT / 2) if axis == 0 else (half, t, HEIGHT / 2)
            boxes.append((centre, size))
    if gap_z is not None:  # a lintel and a sill make the opening a window-like gate
        for z0, z1 in ((0.0, gap_z[0]), (gap_z[1], HEIGHT)):
            centre = (at, gap_centre, (z0 + z1) / 2) if axis == 0 else (gap_centre, at, (z0 + z1) / 2)
            size = (t, gap / 2, (z1 - z0) / 2) if axis == 0 else (gap / 2, t, (z1 - z0) / 2)
            boxes.append((centre, size))
    return boxes


def build_map(name: str) -> DroneMap:
    """The map called ``name`` (one of :data:`MAPS`)."""
    if name not in MAP_SEEDS:
        raise ValueError(f"unknown map {name!r}, expected one of {MAPS}")
    rng = np.random.default_rng(MAP_SEEDS[name])
    boxes = _room()
    if name == "complex":
        for axis, at in ((0, -3.3), (0, 3.3), (1, 0.0)):  # three rooms in a row, split by a corridor wall
            boxes += _wall_with_gap(axis, at, float(rng.uniform(-6.0, 6.0)), 2.0)
        boxes.append(((float(rng.uniform(-6, 6)), 6.5, HEIGHT / 2), (1.2, 0.15, HEIGHT / 2)))
    elif name == "gt":
        for at in (-6.0, -2.0, 2.0, 6.0):
            z0 = float(rng.uniform(0.6, 1.6))
            boxes += _wall_with_gap(0, at, float(rng.uniform(-6.0, 6.0)), 2.5, gap_z=(z0, z0 + 1.8))
    elif name == "cloud":
        for _ in range(28):
            centre = (float(rng.uniform(-8.5, 8.5)), float(rng.uniform(-8.5, 8.5)), float(rng.uniform(0.8, 3.2)))
            boxes.append((centre, tuple(float(v) for v in rng.uniform(0.25, 0.6, size=3))))
    else:  # pyramid
        for _ in range(4):
            x, y = (float(v) for v in rng.uniform(-6.5, 6.5, size=2))
            half, z = 2.0, 0.0
            for _ in range(3):
                boxes.append(((x, y, z + 0.5), (half, half, 0.5)))
                half, z = half - 0.6, z + 1.0
    return DroneMap(name, tuple(boxes))
