"""From world positions to a followable path on the occupancy grid.

The planner's rules live in :mod:`~fetchd.navigation.astar`; this module
decides *what* it plans on and *to where*:

* the robot plans through cells it knows to be free, outside obstacles
  inflated by the robot's radius — frontiers are chosen inside the free space
  reachable that way, so exploration never needs to plan through the unknown;
* the floor within ``ray_min`` of the camera is never observed, so the cells
  the robot's own footprint has swept (``grid.swept``) count as free;
* a target object's own cell is an obstacle (or unknown): the goal becomes
  the traversable cell nearest to it within ``reach`` (the planner's
  ``goal_radius``), and the approach finishes the last centimetres by creeping
  up to the standoff;
* when known free space has no path, :func:`plan_crossing` may **cross the
  unknown and the uncertain at a cost**: unknown cells clear of every seen
  obstacle cost ``UNKNOWN_COST`` per metre, cells blocked only by the inflation
  of *uncertain* hits (seen from one viewpoint: a few stray returns on a door
  frame seen at a slant) cost ``UNCERTAIN_COST``, and certain obstacles stay
  walls. The reactive check is the guard on such a path; what the robot sees on
  the way redraws the map and the next plan;
* a gap the robot fits but the full margin shuts is squeezed through with a
  smaller one (:mod:`~fetchd.navigation.squeeze`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .grid import OccupancyGrid
from .planner import WorldPlan, plan_path

#: step-cost multipliers of plan_crossing: unknown space clear of obstacles, and the inflated
#: margin of obstacles seen from one viewpoint only
UNKNOWN_COST = 3.0
UNCERTAIN_COST = 8.0
#: step-cost multiplier of a trail cell inside the inflated margin (see plan_route): enough to step off
#: a trail that hugs a table for the clear floor beside it, low enough that A* (whose expansions grow
#: with the price of the cells it must cross) still reaches a doorway only the trail keeps open
TRAIL_COST = 3.0


def traversable(grid: OccupancyGrid) -> np.ndarray:
    """Cells the robot's centre may occupy: known free (or swept) and clear of inflated obstacles,
    or on the trail its centre has already driven (unless an obstacle has since been seen there).

    Obstacles grow by ``robot_radius + path_clearance``: a shortest path hugs the
    inflated edge, and without the extra clearance the reactive corridor (the
    robot's width plus a small margin) would graze every door frame it passes.
    """
    clear = clear_of_obstacles(grid)
    # the trail stays open through inflation, but not through an obstacle seen on it since
    return clear | (grid.trail.astype(bool) & ~grid.occupied())


def clear_of_obstacles(grid: OccupancyGrid) -> np.ndarray:
    """Known free (or swept) cells outside the obstacles inflated by ``robot_radius + path_clearance``."""
    free = grid.free() | grid.swept
    return free & ~grid.inflated(grid.cfg.robot_radius + grid.cfg.path_clearance)


def plan_route(grid: OccupancyGrid, start: tuple[float, float],
               goal: tuple[float, float], *, reach: float = 0.0,
               blocked: np.ndarray | None = None, goal_blocked: np.ndarray | None = None) -> WorldPlan:
    """Plan through known free space from world ``start`` to ``goal`` (or within ``reach`` of it).

    ``blocked`` (``~traversable(grid)``) may be passed in when planning to several
    goals on the same map, so the inflation is computed once. Trail cells inside the
    inflated margin cost ``TRAIL_COST`` a step and no shortcut crosses them: the trail is
    there for the doorway whose frame stray hits have grown shut, not to be followed along
    the table edge the robot crept up to (the reactive check stops it there, seen in the
    simulator: a return home that never left the target's side).
    """
    if blocked is None:
        blocked = ~traversable(grid)
    clear = clear_of_obstacles(grid)
    trail_only = ~blocked & ~clear
    if not trail_only.any():
        return plan_path(grid, start, goal, grid.cfg, blocked=blocked, goal_radius=reach, goal_blocked=goal_blocked)
    weights = np.where(trail_only, TRAIL_COST, 1.0)
    return plan_path(grid, start, goal, grid.cfg, blocked=blocked, goal_radius=reach, weights=weights,
                     simplify_blocked=~clear, goal_blocked=goal_blocked)


def crossing_costs(grid: OccupancyGrid) -> tuple[np.ndarray, np.ndarray]:
    """``(blocked, weights)`` for a plan that may cross the unknown and the uncertain (see above)."""
    radius = grid.cfg.robot_radius + grid.cfg.path_clearance
    known = traversable(grid)
    hard = grid.inflated(radius, certain_only=True) & ~known
    occupied = grid.occupied()
    unknown = grid.unknown() & ~grid.swept & ~grid.inflated(radius)
    weights = np.where(known, 1.0, np.where(unknown, UNKNOWN_COST, UNCERTAIN_COST))
    return hard | (occupied & ~known), weights


def plan_crossing(grid: OccupancyGrid, start: tuple[float, float], goal: tuple[float, float], *,
                  reach: float = 0.0, goal_blocked: np.ndarray | None = None) -> WorldPlan:
    """Like :func:`plan_route`, but through unknown and uncertain cells at a cost (see above)."""
    blocked, weights = crossing_costs(grid)
    plan = plan_path(grid, start, goal, grid.cfg, blocked=blocked, goal_radius=reach, weights=weights,
                     goal_blocked=goal_blocked)
    if plan.ok:
        return dataclasses.replace(plan, reason="crossing unknown space at a cost")
    return plan
