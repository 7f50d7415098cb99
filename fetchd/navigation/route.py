"""From world positions to a followable path on the occupancy grid.

The planner's rules live in :mod:`~fetchd.navigation.astar`; this module
decides *what* it plans on and *to where*:

* the robot plans through cells it knows to be free, outside obstacles
  inflated by the robot's radius — frontiers are chosen inside the free space
  reachable that way, so exploration never needs to plan through the unknown;
* the floor within ``ray_min`` of the camera is never observed, so the cells
  the robot's own footprint has swept (``swept``) count as free;
* a target object's own cell is an obstacle (or unknown): the goal becomes
  the traversable cell nearest to it within ``reach``, and the approach
  finishes the last centimetres by creeping up to the standoff.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .astar import plan, simplify
from .grid import OccupancyGrid, disk_kernel, inflate


@dataclass
class Route:
    """A planned path in world coordinates (or the reason there is none)."""

    waypoints: list[tuple[float, float]] = field(default_factory=list)
    reason: str = ""
    cost_m: float = 0.0
    expansions: int = 0

    @property
    def ok(self) -> bool:
        return bool(self.waypoints)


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
    """Cells the robot's centre may occupy: known free (or swept) and clear of inflated obstacles."""
    free = grid.free() | swept.mask
    return free & ~grid.inflated()


def plan_route(grid: OccupancyGrid, swept: Swept, start: tuple[float, float],
               goal: tuple[float, float], *, reach: float = 0.0) -> Route:
    """Plan from world ``start`` to world ``goal`` (or the nearest traversable cell within ``reach``)."""
    cfg = grid.cfg
    ok = traversable(grid, swept)
    sr, sc = grid.world_to_cell(*start)
    if not grid.in_bounds(sr, sc):
        return Route(reason=f"the robot at ({start[0]:.2f}, {start[1]:.2f}) is outside the map")
    # the robot stands here, whatever the map thinks; and if it stands too close to an
    # obstacle (inside the inflation), let it leave through the free cells around it
    escape = int(np.ceil((float(cfg["robot_radius"]) + 0.1) / grid.resolution))
    n = grid.size
    r0, r1, c0, c1 = max(sr - escape, 0), min(sr + escape + 1, n), max(sc - escape, 0), min(sc + escape + 1, n)
    around = (grid.free() | swept.mask)[r0:r1, c0:c1] & ~grid.occupied()[r0:r1, c0:c1]
    ok[r0:r1, c0:c1] |= around
    ok[sr, sc] = True
    gr, gc = grid.world_to_cell(*goal)
    if not grid.in_bounds(gr, gc):
        return Route(reason=f"goal ({goal[0]:.2f}, {goal[1]:.2f}) is outside the map")
    if not ok[gr, gc]:
        if reach <= 0:
            return Route(reason=f"goal ({goal[0]:.2f}, {goal[1]:.2f}) is not known free space clear "
                                f"of obstacles")
        cell = _nearest_ok(ok, (gr, gc), reach / grid.resolution)
        if cell is None:
            return Route(reason=f"no free cell within {reach:.2f} m of ({goal[0]:.2f}, {goal[1]:.2f}) yet")
        gr, gc = cell
    result = plan(~ok, (sr, sc), (gr, gc), int(cfg["astar_max_expansions"]))
    if not result.ok:
        return Route(reason=result.reason or result.status, expansions=result.expansions)
    cells = simplify(result.path, ~ok, float(cfg["waypoint_spacing"]) / grid.resolution)
    points = [grid.cell_to_world(r, c) for r, c in cells]
    return Route(points, "", result.cost * grid.resolution, result.expansions)


def _nearest_ok(ok: np.ndarray, cell: tuple[int, int], radius_cells: float) -> tuple[int, int] | None:
    r, c = cell
    k = int(np.ceil(radius_cells))
    n = ok.shape[0]
    r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, n), max(c - k, 0), min(c + k + 1, n)
    window = ok[r0:r1, c0:c1]
    rr, cc = np.nonzero(window)
    if rr.size == 0:
        return None
    d2 = (rr + r0 - r) ** 2 + (cc + c0 - c) ** 2
    keep = d2 <= radius_cells ** 2
    if not keep.any():
        return None
    i = int(np.argmin(np.where(keep, d2, np.iinfo(np.int64).max)))
    return int(rr[i] + r0), int(cc[i] + c0)


__all__ = ["Route", "Swept", "plan_route", "traversable", "inflate"]
