"""Where vision mode roams next: the coverage rule that picks a leg from the last scan.

After a full turn without the target, the robot must look from somewhere else,
and the search is only as good as that choice. Each clear heading of the scan
(:func:`.vision_openings.openings`) is scored by what driving along it would
show that no look has shown yet — the unseen cells of the
:class:`~.coverage.CoverageMemory` along it, out to where the robot would stop
plus the range it sees from there, and (for less, as walls are unknown) those
near where it would stop — with a bonus for doorways into unseen space
(other rooms are reached only through them), for the middle of wide openings,
and for length, and penalties for going back the way it came and for ending
where it has already stood to scan. A doorway leg runs through the gap and
``BEYOND_DOOR`` into the room behind it; other legs run ``vision_roam_dist``.

A leg with nothing unseen along or near it is *fruitless*: the controller counts those
in a row to decide that everywhere it can reach has been searched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

from ..drivers.types import Pose2D, wrap_angle
from .coverage import CoverageMemory
from .vision_openings import openings

#: a leg stops this much short of the scanned corridor depth less the reactive stop (m)
LEG_MARGIN = 0.2
#: a doorway leg goes this far past the wall the gap is in (m), so the next scan is from inside
BEYOND_DOOR = 1.0
#: headings within this of the way the last leg came from count as going back (rad)
BACK_ANGLE = math.radians(60)
#: a scan from a leg's end may show unseen cells this near it (m); walls are unknown, so these
#: count for less than the cells seen on the way
NEAR_RADIUS = 2.0
#: score weights: per unseen cell on the way; per unseen cell near the end; doorway into unseen
#: space; per metre of leg; per radian of margin (up to MARGIN_CAP); going back; per earlier scan
#: at the leg's end
W_UNSEEN, W_NEAR, W_DOOR, W_LENGTH, W_MARGIN, W_BACK, W_STOOD = 1.0, 0.3, 4.0, 0.3, 2.0, 3.0, 1.5
MARGIN_CAP = math.radians(30)


@dataclass(frozen=True)
class Leg:
    """A roaming leg: turn to ``heading``, drive ``length`` m; ``unseen`` cells along it or near
    its end."""

    heading: float
    length: float
    unseen: int
    doorway: bool
    score: float

    @property
    def fruitless(self) -> bool:
        return self.unseen == 0

    def describe(self) -> str:
        what = "through a doorway" if self.doorway else "along the most promising opening"
        return (f"{what} at {math.degrees(self.heading):.0f} deg, {self.length:.1f} m, "
                f"{self.unseen} unseen cell{'s' if self.unseen != 1 else ''} along or near it")


def choose_leg(views: Iterable[tuple[float, float]], pose: Pose2D, memory: CoverageMemory,
               need: float, stop_dist: float, roam_dist: float,
               came_from: float | None = None) -> Leg | None:
    """The best leg from ``pose`` given a scan's ``views`` ((heading, corridor depth) pairs), or
    None when no heading is clear for ``need`` metres."""
    best: Leg | None = None
    for o in openings(views, need):
        room = o.depth - stop_dist - LEG_MARGIN
        if room <= 0.0:
            continue
        length = min(room, max(roam_dist, o.door_dist + BEYOND_DOOR) if o.doorway else roam_dist)
        unseen = memory.unseen_along(pose.x, pose.y, o.heading, min(o.depth, length + memory.see_range))
        end_x = pose.x + length * math.cos(o.heading)
        end_y = pose.y + length * math.sin(o.heading)
        near = memory.unseen_near(end_x, end_y, NEAR_RADIUS)
        back = came_from is not None and abs(wrap_angle(o.heading - came_from)) < BACK_ANGLE
        score = (W_UNSEEN * unseen + W_NEAR * near + (W_DOOR if o.doorway and (unseen or near) else 0.0)
                 + W_LENGTH * length
                 + W_MARGIN * min(o.margin, MARGIN_CAP) - (W_BACK if back else 0.0)
                 - W_STOOD * memory.stood_at(end_x, end_y))
        if best is None or score > best.score:
            best = Leg(o.heading, length, unseen + near, o.doorway, score)
    return best
