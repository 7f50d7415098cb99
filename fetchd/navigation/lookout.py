"""Where the robot can stand to look at something: a spot it fits on, with a clear line of sight.

Why the map is asked before a look-out is driven to: a spot picked by geometry
alone (1.5 m from a person, on a bearing) lands in a wall or a sofa as often
as not in a furnished home. A goto to it then ends, after reactive stops and
seconds of driving, in "the goal is inside an obstacle" — and a look at the
person from that side is lost although a spot 20° round or 0.3 m nearer was
open floor (random world 12: the astronaut's only view of the face was from a
side whose 1.5 m spot lay in the inflated margin of a wall).

A spot's score says how good it is on this map: :data:`FREE` (known floor,
clear of obstacles inflated by the robot's radius and path clearance, and
nothing seen between it and the thing), :data:`UNKNOWN` (not known free, but
clear of every seen obstacle and of the line of sight: the crossing planner
may get there at a cost), :data:`BLOCKED` (in an obstacle's margin, outside
the map, or a seen obstacle on the line of sight: a wall between the spot and
the thing).
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from .grid import OccupancyGrid
from .lines import bresenham

BLOCKED, UNKNOWN, FREE = 0, 1, 2
#: the line of sight is checked up to this far (m) from the thing: its own cells are an obstacle
SIGHT_END = 0.35


def lookout_scores(grid: OccupancyGrid, spots: Sequence[tuple[float, float]],
                   towards: tuple[float, float]) -> list[int]:
    """The score of each spot (see the module docstring) for looking at ``towards``."""
    if not spots:
        return []
    occupied = grid.occupied()
    margin = grid.inflated(grid.cfg.robot_radius + grid.cfg.path_clearance)
    free = grid.free() | grid.swept
    out = []
    for x, y in spots:
        r, c = grid.world_to_cell(x, y)
        if not grid.in_bounds(r, c) or margin[r, c] or not _in_sight(grid, occupied, (x, y), towards):
            out.append(BLOCKED)
        else:
            out.append(FREE if free[r, c] else UNKNOWN)
    return out


def _in_sight(grid: OccupancyGrid, occupied: np.ndarray, spot: tuple[float, float],
              towards: tuple[float, float]) -> bool:
    """No seen obstacle on the segment from ``spot`` to ``SIGHT_END`` short of ``towards``."""
    dx, dy = towards[0] - spot[0], towards[1] - spot[1]
    dist = math.hypot(dx, dy)
    if dist <= SIGHT_END:
        return True
    k = (dist - SIGHT_END) / dist
    r0, c0 = grid.world_to_cell(*spot)
    r1, c1 = grid.world_to_cell(spot[0] + k * dx, spot[1] + k * dy)
    for r, c in bresenham(r0, c0, r1, c1):
        if grid.in_bounds(r, c) and occupied[r, c]:
            return False
    return True


def best_spot(candidates: Iterable[tuple[float, float]], scores: Iterable[int]) -> tuple[float, float] | None:
    """The first candidate of the best score above :data:`BLOCKED` (candidates come in the
    caller's order of preference), or None when every one is blocked."""
    best, best_score = None, BLOCKED
    for spot, score in zip(candidates, scores):
        if score > best_score:
            best, best_score = spot, score
    return best
