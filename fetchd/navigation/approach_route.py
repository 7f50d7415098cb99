"""Where an approach's path ends: the stand spot's choice, on the map, for a target's position.

Kept apart from :mod:`.mapped` (the behaviours that run every cycle) because it is
a pure question of the grid: given where the robot is, where the target is, how
far off the robot should stand (the target kind's ``standoff``), which way a tag
faces, and which stand spots to keep away from, which path? The order of the
plans tried is the policy (see :func:`approach_routes`); the planners are
:mod:`.route` and :mod:`.squeeze`.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .route import plan_crossing, plan_route, traversable
from .squeeze import plan_squeeze

#: an approach's path ends within the standoff plus this (m) of the target when the map allows it
#: (on the target's side of its table, where the creep can finish), else within the standoff plus
#: the loose slack
APPROACH_TIGHT_SLACK, APPROACH_REACH_SLACK = 0.1, 0.35
#: an approach to a tag from its front ends within this (m) of the point a standoff out along its normal
FRONT_REACH = 0.15
#: an approach told to avoid stand spots ends at least this far (m) from each while it can
AVOID_RADIUS = 0.35


def approach_route(grid, start, goal, standoff: float, facing: float | None = None, avoid=()):
    """:func:`approach_routes` ending away from the ``avoid`` stand spots (within AVOID_RADIUS
    of one: a grasp from there said the target was out of the arm's reach) while one does,
    else ending anywhere: a target that stands deep on its table from one side stands near
    its edge on another (random worlds 8 and 17 failed three grasps from a side where it lay deep)."""
    if avoid:
        route = approach_routes(grid, start, goal, standoff, facing, spots_mask(grid, avoid))
        if route.ok:
            return route
    return approach_routes(grid, start, goal, standoff, facing)


def spots_mask(grid, spots) -> np.ndarray:
    """Cells of ``grid`` within AVOID_RADIUS of any of ``spots`` (world x, y)."""
    mask = np.zeros(grid.log_odds.shape, dtype=np.uint8)
    radius = max(1, int(round(AVOID_RADIUS / grid.resolution)))
    for x, y in spots:
        r, c = grid.world_to_cell(x, y)
        cv2.circle(mask, (int(c), int(r)), radius, 1, -1)
    return mask.astype(bool)


def approach_routes(grid, start, goal, standoff: float, facing: float | None = None,
                    goal_blocked: np.ndarray | None = None):
    """The path of an approach. A target with a ``facing`` (a tag: the map heading of its
    outward normal) is approached from the front first: a path ending within FRONT_REACH of
    the point ``standoff`` out along the normal, from where the tag stays in view for the
    drop (an approach that ends beside or behind a bin cannot see its tag again). Then, or
    for any other target, one ending where the last creep can finish (within the
    standoff plus ``APPROACH_TIGHT_SLACK``: the target's own side of its table), over mapped
    floor or else across unknown floor at a cost (the reactive check guards), then one ending
    anywhere near — with the target's side not mapped yet, the known floor nearest the target
    within the loose reach is across its table, where the creep stops at the edge out of the
    arm's reach — then a squeeze through a gap the full margin shuts (seen through it). The
    planner's goal is the free cell nearest the target within the reach, so the first plan is
    the old one whenever that cell is near enough. ``goal_blocked``: cells no path may end in."""
    blocked = ~traversable(grid)          # the inflation once, for both plans on mapped floor
    ends = goal_blocked
    if facing is not None:
        front = (goal[0] + standoff * math.cos(facing), goal[1] + standoff * math.sin(facing))
        route = plan_route(grid, start, front, reach=FRONT_REACH, blocked=blocked, goal_blocked=ends)
        if route.ok:
            return route
    tight, loose = standoff + APPROACH_TIGHT_SLACK, standoff + APPROACH_REACH_SLACK
    route = plan_route(grid, start, goal, reach=tight, blocked=blocked, goal_blocked=ends)
    if not route.ok:      # the target's side not mapped yet: across unknown floor at a cost
        route = plan_crossing(grid, start, goal, reach=tight, goal_blocked=ends)
    if not route.ok:
        route = plan_route(grid, start, goal, reach=loose, blocked=blocked, goal_blocked=ends)
    if not route.ok:
        route = plan_squeeze(grid, start, goal, reach=loose, goal_blocked=ends)
    return route
