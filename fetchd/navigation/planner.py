"""Planning in world coordinates on an occupancy grid: what the navigator calls.

:func:`plan_path` inflates the grid's obstacles by ``robot_radius``, moves the
start and goal to the nearest acceptable cell when they fall inside the
inflated margin (the robot may stand closer to a wall than its margin after a
reactive stop; an approach goal is the target object itself), runs
:func:`~fetchd.navigation.astar.plan` with ``astar_max_expansions`` and
simplifies the path to about one waypoint per ``waypoint_spacing``. Failures
carry A*'s status and reason, so ``status`` and the mission can tell
"unreachable" (explore more, or switch to vision mode) from "capped".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from . import astar
from .grid import OccupancyGrid
from .params import section


@dataclass(frozen=True)
class WorldPlan:
    """A planned path: waypoints in world metres, cost in metres, A*'s status and reason."""

    status: str
    waypoints: list[tuple[float, float]] = field(default_factory=list)
    cells: list[tuple[int, int]] = field(default_factory=list)
    cost: float = float("inf")
    expansions: int = 0
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_dict(self) -> dict:
        return {"status": self.status, "reason": self.reason, "cost_m": self.cost,
                "expansions": self.expansions, "waypoints": [list(w) for w in self.waypoints]}


def plan_path(grid: OccupancyGrid, start: tuple[float, float], goal: tuple[float, float], cfg: Mapping, *,
              blocked: np.ndarray | None = None, goal_radius: float = 0.0,
              certain_only: bool = False, weights: np.ndarray | None = None,
              simplify_blocked: np.ndarray | None = None, goal_blocked: np.ndarray | None = None) -> WorldPlan:
    """Plan from world ``start`` to world ``goal``.

    ``goal_radius`` (m) lets the goal move to the nearest free cell within that
    distance (an approach passes the standoff); ``blocked`` overrides the
    inflated grid (a caller that also blocks unknown space passes its own); ``weights``
    prices each cell's step (:func:`~.astar.plan`). ``simplify_blocked`` (default ``blocked``) is
    what a shortcut between waypoints may not cross; the path's own cells always may be crossed,
    so a path that must pass costly cells keeps to them rather than cut a corner through them.
    ``goal_blocked`` marks cells the path may cross but not end in (a stand spot already tried).
    """
    cfg = section(cfg)
    res = grid.resolution
    if blocked is None:
        blocked = grid.inflated(certain_only=certain_only)
    radius_cells = cfg.robot_radius / res + 1.0
    s_cell = astar.nearest_free(blocked, grid.world_to_cell(*start), radius_cells)
    if s_cell is None:
        return WorldPlan("invalid", reason=f"the robot at ({start[0]:.2f}, {start[1]:.2f}) is boxed in by "
                                           f"obstacles or outside the map")
    ends = blocked if goal_blocked is None else blocked | goal_blocked
    g_cell = astar.nearest_free(ends, grid.world_to_cell(*goal), max(goal_radius / res, 0.0))
    if g_cell is None:
        return WorldPlan("invalid", reason=f"goal ({goal[0]:.2f}, {goal[1]:.2f}) is inside an obstacle "
                                           f"(inflated by {cfg.robot_radius} m) or outside the map")
    res_ = astar.plan(blocked, s_cell, g_cell, cfg.astar_max_expansions, weights=weights)
    if not res_.ok:
        return WorldPlan(res_.status, expansions=res_.expansions, reason=res_.reason)
    if simplify_blocked is None:
        simplify_blocked = blocked
    else:
        simplify_blocked = simplify_blocked.copy()
        rows, cols = zip(*res_.path)
        simplify_blocked[list(rows), list(cols)] = False
    cells = astar.simplify(res_.path, simplify_blocked, cfg.waypoint_spacing / res)
    xs, ys = grid.cell_to_world(np.array([c[0] for c in cells]), np.array([c[1] for c in cells]))
    waypoints = [(float(x), float(y)) for x, y in zip(xs, ys)]
    waypoints[0] = (float(start[0]), float(start[1]))
    return WorldPlan("ok", waypoints, cells, res_.cost * res, res_.expansions)
