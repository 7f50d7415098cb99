"""Openings in a vision-mode scan: which headings are clear, and which look like doorways.

While vision mode turns a full circle it records, per heading, the reactive
check's corridor depth (how far the robot could drive that way before something
in its path). That profile is all it knows about the room, and it is enough to
find the way out: a doorway is a heading whose corridor runs far past the wall
the headings either side of it end on — the robot's corridor fits through the
gap, the wall beside it does not. Rooms in a home connect through such gaps, so
taking them is how a search without a map reaches the other rooms; a heading in
the middle of a wide clear run is the next best (the widest opening).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

from ..drivers.types import wrap_angle

#: depths beyond this are capped (m): an empty corridor reads as infinite, and the camera
#: sees no further than ~10 m anyway
DEPTH_CAP = 8.0
#: the headings either side of a doorway that must end on its wall: this far from it (rad)
SIDE_NEAR, SIDE_FAR = math.radians(10), math.radians(40)
#: a doorway's corridor runs at least this much further than the wall either side of it (m)
DOOR_JUMP = 1.0


@dataclass(frozen=True)
class Opening:
    """One clear heading of a scan.

    ``depth``: its corridor depth, m (capped at DEPTH_CAP); ``margin``: the angle (rad)
    to the nearest heading that is not clear, so the middle of a wide opening has a
    large one; ``doorway``: the corridor passes a gap in a wall, ``door_dist`` (m)
    away.
    """

    heading: float
    depth: float
    margin: float
    doorway: bool = False
    door_dist: float | None = None


def _side_min(views: list[tuple[float, float]], heading: float, sign: float) -> float | None:
    """The nearest depth among the headings SIDE_NEAR..SIDE_FAR to one side of ``heading``."""
    side = [d for h, d in views if SIDE_NEAR <= sign * wrap_angle(h - heading) <= SIDE_FAR]
    return min(side) if side else None


def openings(views: Iterable[tuple[float, float]], need: float) -> list[Opening]:
    """The headings of ``views`` ((heading, corridor depth) pairs) whose depth is at least
    ``need`` metres, with their margins and doorway flags."""
    views = [(wrap_angle(h), min(d, DEPTH_CAP)) for h, d in views]
    if any(math.isnan(d) for _, d in views):
        raise ValueError("scan depths must be numbers (inf for an empty corridor), not NaN")
    closed = [h for h, d in views if d < need]
    out: list[Opening] = []
    for h, d in views:
        if d < need:
            continue
        margin = min((abs(wrap_angle(c - h)) for c in closed), default=math.pi)
        left, right = _side_min(views, h, 1.0), _side_min(views, h, -1.0)
        doorway = left is not None and right is not None and max(left, right) + DOOR_JUMP <= d
        out.append(Opening(h, d, margin, doorway, max(left, right) if doorway else None))
    return out
