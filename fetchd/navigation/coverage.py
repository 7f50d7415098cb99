"""A coarse memory of where the vision-only search has already looked and stood.

Vision mode runs because the map failed (or is not wanted), so it may not build
one; but a search with no memory at all turns in the same spots and drives the
same legs again, and never gets round to the room behind the door. This is the
least memory that stops that: the floor as square cells of ``cell`` metres in
odometry coordinates, each remembering

* whether the camera has *seen* it — some look (a scan or a leg driven) passed
  over it within ``see_range`` of the robot, the range at which a small object
  is still big enough in the image to be detected — and
* how many times the robot has *stood* in it to scan.

Nothing about walls or free space is kept (that would be a map, and mapped
mode's failure modes with it): where the robot can go is decided each time from
the latest scan's depth. Cells are large enough that odometry drift of a few
percent moves a boundary by a fraction of a cell over a home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

#: side of a memory cell, m
CELL = 1.0
#: a look marks cells along its ray up to this range (m): a small object further away is too
#: few pixels for the detector, so that floor does not count as searched
SEE_RANGE = 3.5
#: spacing of the samples along a ray (m); a quarter cell misses no cell a ray crosses by much
STEP = 0.25


@dataclass
class CoverageMemory:
    """Seen and stood-in cells keyed by integer (i, j) = floor(x / cell), floor(y / cell)."""

    cell: float = CELL
    see_range: float = SEE_RANGE
    seen: set[tuple[int, int]] = field(default_factory=set)
    stood: dict[tuple[int, int], int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (self.cell > 0.0 and math.isfinite(self.cell)):
            raise ValueError(f"coverage cell size {self.cell!r}: must be a positive number of metres")
        if not (self.see_range >= 0.0 and math.isfinite(self.see_range)):
            raise ValueError(f"coverage see_range {self.see_range!r}: must be a finite distance >= 0 m")

    def key(self, x: float, y: float) -> tuple[int, int]:
        return (math.floor(x / self.cell), math.floor(y / self.cell))

    def _ray(self, x: float, y: float, heading: float, length: float):
        """The distinct cells a ray from (x, y) crosses within ``length`` m, nearest first."""
        c, s = math.cos(heading), math.sin(heading)
        out: list[tuple[int, int]] = []
        n = max(0, int(length / STEP))
        for k in range(n + 1):
            d = k * STEP
            cell = self.key(x + d * c, y + d * s)
            if not out or out[-1] != cell:
                if cell not in out:
                    out.append(cell)
        return out

    def look(self, x: float, y: float, heading: float, depth: float = math.inf) -> None:
        """The camera looked along ``heading`` from (x, y) and the view was open for ``depth`` m."""
        for cell in self._ray(x, y, heading, min(depth, self.see_range)):
            self.seen.add(cell)

    def stand(self, x: float, y: float) -> None:
        """The robot scanned (turned a full circle) from (x, y)."""
        k = self.key(x, y)
        self.stood[k] = self.stood.get(k, 0) + 1

    def stood_at(self, x: float, y: float) -> int:
        return self.stood.get(self.key(x, y), 0)

    def unseen_along(self, x: float, y: float, heading: float, length: float) -> int:
        """How many cells a ray from (x, y) would cross within ``length`` m that no look has seen."""
        if not math.isfinite(length) or length <= 0.0:
            return 0
        return sum(1 for cell in self._ray(x, y, heading, length) if cell not in self.seen)

    def unseen_near(self, x: float, y: float, radius: float) -> int:
        """How many cells with their centre within ``radius`` m of (x, y) no look has seen: what a
        scan from there might show (walls unknown, so an upper bound)."""
        if not math.isfinite(radius) or radius <= 0.0:
            return 0
        i0, j0 = self.key(x - radius, y - radius)
        i1, j1 = self.key(x + radius, y + radius)
        n = 0
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                cx, cy = (i + 0.5) * self.cell, (j + 0.5) * self.cell
                if math.hypot(cx - x, cy - y) <= radius and (i, j) not in self.seen:
                    n += 1
        return n
