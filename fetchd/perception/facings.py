"""Which way each tag faces: the heading of its outward normal on the map, from its recent sightings.

Why keep it: a tag bin is approached from the side its tag is read from. The
tracker (:mod:`.localise`) keeps only where a target is, and an approach that
ends within the standoff on whatever side the path arrives from may stand
beside the bin, or behind it, where the tag cannot be seen again for the drop
(in random world 5 of the mission bench: "tag:0 is not in view after looking
4 s where it was last seen", twice, and the mission failed at the bin).

Why not the drop's direction too: aimed behind the tag along the averaged
normal instead of along the line from the robot, `fetchd demo` landed the
banana outside the bin in 2 of 6 runs (0.21 m and 0.34 m from its centre),
against 4 of 4 inside along the line: the normals of a 0.17 m tag's pose fits
at 320-640 px are too loose for a 0.30 m bin.

The facing is the circular mean of the last ``keep`` normals' horizontal
headings. A normal that is mostly vertical (a tag lying on a lid, or a pose
fit gone wrong) says nothing about a side and is left out.
"""

from __future__ import annotations

import math
from collections import deque

#: normals whose horizontal part is shorter than this (of a unit vector) are left out
MIN_HORIZONTAL = 0.5
#: sightings of one tag the facing is averaged over
KEEP = 15
#: a facing whose headings spread this much (mean resultant length below this) is no facing
MIN_AGREEMENT = 0.8


class TagFacings:
    """Per target text (``tag:ID``), the recent normals' headings (not thread-safe: the perception
    worker holds its lock around every call)."""

    def __init__(self, keep: int = KEEP) -> None:
        if keep < 1:
            raise ValueError(f"keep {keep!r}: must be at least 1 sighting")
        self.keep = int(keep)
        self._headings: dict[str, deque[float]] = {}

    def add(self, key: str, normal) -> bool:
        """Fold in one sighting's outward normal (world x, y, z); False when it is left out."""
        try:
            nx, ny, _ = (float(v) for v in normal)
        except (TypeError, ValueError):
            return False
        if not (math.isfinite(nx) and math.isfinite(ny)) or math.hypot(nx, ny) < MIN_HORIZONTAL:
            return False
        self._headings.setdefault(key, deque(maxlen=self.keep)).append(math.atan2(ny, nx))
        return True

    def heading(self, key: str) -> float | None:
        """The map heading (rad) the tag faces (its outward normal), or None when it has no
        sightings that agree on one."""
        found = self._headings.get(key)
        if not found:
            return None
        c = sum(math.cos(h) for h in found) / len(found)
        s = sum(math.sin(h) for h in found) / len(found)
        if math.hypot(c, s) < MIN_AGREEMENT:
            return None
        return math.atan2(s, c)

    def forget(self, key: str | None = None) -> None:
        """Forget one tag's sightings, or all."""
        if key is None:
            self._headings.clear()
        else:
            self._headings.pop(key, None)
