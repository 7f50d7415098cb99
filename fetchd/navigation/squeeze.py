"""Narrow passages: planning with the reactive corridor's clearance instead of the full margin.

The planner keeps ``robot_radius + path_clearance`` (0.25 m) from every
obstacle, so an 0.8 m doorway leaves a 0.3 m band to plan in, and a gap the
robot can physically pass but narrower than 0.5 m leaves none: a doorway split
by a wall that ends in it (the random worlds make these), or one whose frame a
slanted view has drawn a cell or two thick, shuts a whole room (seen in the
simulator: seed 6 spent its 600 s looking at the rooms it had already mapped).

A *squeeze* plans through such a gap with obstacles inflated only by
``robot_radius`` (the footprint plus ``footprint_margin``), without the
``path_clearance`` that keeps a plan's path off the reactive corridor: the
body still fits, the map's walls are a cell thicker than the real ones more
often than not (a wall's cell holds its surface anywhere in its 5 cm), and the
reactive check, which sees the real gap in the latest depth frame, is the
guard. (Seed 6's split doorway is 0.52 m wide; its map gap keeps 0.21 m from
its middle to the nearest wall cell: shut at 0.25 m, open at 0.2 m.) The band the full margin would
have kept clear costs more the nearer it is to an obstacle
(``SQUEEZE_COST`` at the tight edge), so a squeeze path uses it only where
it must, along the middle of the gap, and is simplified only across cells the
full margin accepts or the path's own cells, so no shortcut hugs a wall.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from .grid import OccupancyGrid, inflate
from .planner import WorldPlan, plan_path

#: step-cost multiplier of a squeeze at the tight edge of the margin (1 where the full margin is kept):
#: high, so a squeeze path leaves the full margin only where it must (the gap), not to cut a corner
SQUEEZE_COST = 100.0


def squeeze_radius(cfg) -> float:
    """The clearance a squeeze keeps (m): the robot's clearance radius, nothing for the path."""
    return cfg.robot_radius


def squeeze_traversable(grid: OccupancyGrid) -> np.ndarray:
    """Like :func:`~.route.traversable`, but with obstacles inflated by :func:`squeeze_radius`."""
    cfg = grid.cfg
    free = grid.free() | grid.swept
    occupied = grid.occupied()
    return (free & ~inflate(occupied, squeeze_radius(cfg) / grid.resolution)) | (
        grid.trail.astype(bool) & ~occupied)


def squeeze_costs(grid: OccupancyGrid, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(blocked, weights)`` of a squeeze, given the planner's usual ``normal`` traversable mask:
    cells outside it cost more the nearer they are to an obstacle, up to ``SQUEEZE_COST``."""
    cfg = grid.cfg
    tight = squeeze_traversable(grid)
    clearance = cv2.distanceTransform((~grid.occupied()).astype(np.uint8), cv2.DIST_L2,
                                      cv2.DIST_MASK_PRECISE) * grid.resolution
    # the band is the cells with clearance in (least, full]: a cell at ``full`` costs half the
    # squeeze price, one just off ``least`` all of it (on 5 cm cells the band is a ring or two)
    full, least, res = cfg.robot_radius + cfg.path_clearance, squeeze_radius(cfg), grid.resolution
    depth = np.clip((full + res - clearance) / (full + res - least), 0.0, 1.0)
    weights = np.where(normal, 1.0, 1.0 + (SQUEEZE_COST - 1.0) * depth)
    return ~(tight | normal), weights


def plan_squeeze(grid: OccupancyGrid, start: tuple[float, float], goal: tuple[float, float], *,
                 reach: float = 0.0, normal: np.ndarray | None = None,
                 goal_blocked: np.ndarray | None = None) -> WorldPlan:
    """Plan from ``start`` to ``goal`` (or within ``reach`` of it) through gaps the full margin
    shuts but the reactive corridor fits (see the module docstring). ``normal`` is
    :func:`~.route.traversable` of the grid, when the caller already has it."""
    if normal is None:
        from .route import traversable
        normal = traversable(grid)
    blocked, weights = squeeze_costs(grid, normal)
    plan = plan_path(grid, start, goal, grid.cfg, blocked=blocked, goal_radius=reach, weights=weights,
                     simplify_blocked=~normal, goal_blocked=goal_blocked)
    if plan.ok:
        return dataclasses.replace(plan, reason="squeezing through a gap narrower than the planner's margin")
    return plan
