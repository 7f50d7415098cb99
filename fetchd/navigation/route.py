"""From world positions to a followable path on the occupancy grid.

The planner's rules live in :mod:`~fetchd.navigation.astar`; this module
decides *what* it plans on and *to where*:

* the robot plans through cells it knows to be free, outside obstacles
  inflated by the robot's radius — frontiers are chosen inside the free space
  reachable that way, so exploration never needs to plan through the unknown;
* the floor within ``ray_min`` of the camera is never observed, so the cells
  the robot's own footprint has swept (``swept``) count as free;
* a target object's own cell is an obstacle (or unknown): the goal becomes
  the traversable cell nearest to it within ``reach`` (the planner's
  ``goal_radius``), and the approach finishes the last centimetres by creeping
  up to the standoff.
"""

from __future__ import annotations

import numpy as np

from .grid import OccupancyGrid, disk_kernel
from .planner import WorldPlan, plan_path


class Swept:
    """Cells the robot's footprint has covered: known free even where the camera never looked."""

    def __init__(self, grid: OccupancyGrid, radius: float) -> None:
        self.mask = np.zeros((grid.size, grid.size), dtype=bool)
        self._grid = grid
        self._kernel = disk_kernel(radius / grid.resolution).astype(bool)

    def add(self, x: float, y: float) -> None:
        r, c = self._grid.world_to_cell(x, y)
        k = self._kernel.shape[0] // 2
        n = self._grid.size
        r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, n), max(c - k, 0), min(c + k + 1, n)
        if r0 >= r1 or c0 >= c1:
            return
        self.mask[r0:r1, c0:c1] |= self._kernel[r0 - (r - k):r1 - (r - k), c0 - (c - k):c1 - (c - k)]


def traversable(grid: OccupancyGrid, swept: Swept) -> np.ndarray:
    """Cells the robot's centre may occupy: known free (or swept) and clear of inflated obstacles.

    Obstacles grow by ``robot_radius + path_clearance``: a shortest path hugs the
    inflated edge, and without the extra clearance the reactive corridor (the
    robot's width plus a small margin) would graze every door frame it passes.
    """
    free = grid.free() | swept.mask
    radius = float(grid.cfg["robot_radius"]) + float(grid.cfg["path_clearance"])
    return free & ~grid.inflated(radius)


def plan_route(grid: OccupancyGrid, swept: Swept, start: tuple[float, float],
               goal: tuple[float, float], *, reach: float = 0.0,
               blocked: np.ndarray | None = None) -> WorldPlan:
    """Plan through known free space from world ``start`` to ``goal`` (or within ``reach`` of it).

    ``blocked`` (``~traversable(grid, swept)``) may be passed in when planning to several
    goals on the same map, so the inflation is computed once.
    """
    if blocked is None:
        blocked = ~traversable(grid, swept)
    return plan_path(grid, start, goal, grid.cfg, blocked=blocked, goal_radius=reach)
