"""Frontiers: where the known free space meets the unknown, clustered, filtered and ranked.

A frontier cell is a free cell with an unknown 8-neighbour. Frontier cells are
grouped by 8-connected flood fill (``cv2.connectedComponentsWithStats``); each
cluster's *goal* is its cell nearest the cluster centroid (a cell of the
cluster, so it is known free) — or, when that cell is too near an obstacle or
not reachable (a doorway seen at a slant, whose frontier hugs the door frame),
the cluster's clear, reachable cell nearest the centroid. A cluster is rejected, with the reason kept for
``status``, when

* it has fewer than ``min_frontier_cells`` cells (depth speckle, not a doorway);
* its goal is within ``frontier_min_robot_dist`` of the robot (the robot
  already sees it; driving there reveals nothing);
* its goal is within ``frontier_obstacle_clearance`` of an occupied cell (a
  goal the robot could not stand on, or would stand on only by brushing a wall);
* its goal is not in the robot's 4-connected component of traversable cells
  (free and outside the inflated obstacles: what the planner reaches) — unreachable;
* its goal lies within ``frontier_blacklist_radius`` of a blacklisted goal.

The rest are scored by the unknown area (m²) within ``frontier_unknown_radius``
of the goal, divided by the straight-line distance from the robot: much to see,
little to drive. Once the target has been glimpsed but cannot be planned to
yet, frontiers within ``sighting_radius`` of the last sighting are multiplied by
``sighting_bonus``, so exploration opens the map around the target first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Mapping

import cv2
import numpy as np

from .grid import inflate
from .params import section


@dataclass(frozen=True)
class Frontier:
    """A frontier cluster that passed the filters, with its score."""

    goal_cell: tuple[int, int]
    goal: tuple[float, float]
    size: int
    unknown_area: float
    distance: float
    score: float
    near_sighting: bool = False

    def to_dict(self) -> dict:
        return {"x": self.goal[0], "y": self.goal[1], "cells": self.size, "unknown_m2": self.unknown_area,
                "distance": self.distance, "score": self.score, "near_sighting": self.near_sighting}


@dataclass(frozen=True)
class RejectedFrontier:
    """A frontier cluster a filter discarded, and why (``reason`` is one of ``REASONS``)."""

    goal_cell: tuple[int, int]
    goal: tuple[float, float]
    size: int
    reason: str

    def to_dict(self) -> dict:
        return {"x": self.goal[0], "y": self.goal[1], "cells": self.size, "reason": self.reason}


REASONS = ("too_small", "too_close", "near_obstacle", "unreachable", "blacklisted")


@dataclass
class FrontierReport:
    """Ranked frontiers (best first) and the rejected clusters with their reasons."""

    frontiers: list[Frontier] = field(default_factory=list)
    rejected: list[RejectedFrontier] = field(default_factory=list)

    @property
    def best(self) -> Frontier | None:
        return self.frontiers[0] if self.frontiers else None

    def rejected_for(self, reason: str) -> list[RejectedFrontier]:
        return [r for r in self.rejected if r.reason == reason]

    def to_dict(self) -> dict:
        return {"frontiers": [f.to_dict() for f in self.frontiers],
                "unreachable": [r.to_dict() for r in self.rejected_for("unreachable")],
                "blacklisted": [r.to_dict() for r in self.rejected_for("blacklisted")],
                "rejected": {reason: len(self.rejected_for(reason)) for reason in REASONS}}


def frontier_cells(free: np.ndarray, unknown: np.ndarray) -> np.ndarray:
    """Free cells with at least one unknown 8-neighbour."""
    near_unknown = cv2.dilate(unknown.astype(np.uint8), np.ones((3, 3), np.uint8),
                              borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    return free & near_unknown


def find_frontiers(free: np.ndarray, unknown: np.ndarray, occupied: np.ndarray,
                   robot_cell: tuple[int, int], cfg: Mapping, *,
                   cell_to_world, blacklist: "FrontierBlacklist | None" = None,
                   sighting: tuple[float, float] | None = None,
                   traversable: np.ndarray | None = None) -> FrontierReport:
    """Cluster, filter and rank the frontiers of a grid seen from ``robot_cell``.

    ``free``, ``unknown`` and ``occupied`` are the grid's masks (pass
    ``grid.free()`` etc., or a snapshot's); ``cell_to_world`` maps (row, col) to
    world (x, y) — the grid's own method. ``traversable`` is where the robot's
    centre may go; pass the planner's own mask, so that "reachable" here means a
    plan will be found (default: free cells clear of obstacles by ``robot_radius``).
    """
    cfg = section(cfg)
    res = cfg.resolution
    report = FrontierReport()
    cells = frontier_cells(free, unknown)
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(cells.astype(np.uint8), connectivity=8)
    if count <= 1:
        return report

    # distance of every cell to the nearest occupied cell, in metres
    clearance = cv2.distanceTransform((~occupied).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * res
    if traversable is None:
        traversable = free & ~inflate(occupied, cfg.robot_radius / res)
    traversable = traversable.copy()
    rr, rc = robot_cell
    h, w = free.shape
    robot_label = -1
    comp = None
    if 0 <= rr < h and 0 <= rc < w:
        traversable[rr, rc] = True  # the robot stands here, whatever the map thinks
        # 4-connected: A* moves diagonally only past a free side cell, so what it reaches is exactly
        # the 4-connected component (an 8-connected one would call a corner-to-corner pinch reachable)
        _, comp = cv2.connectedComponents(traversable.astype(np.uint8), connectivity=4)
        robot_label = int(comp[rr, rc])
    unknown_area = _disk_sum(unknown, cfg.frontier_unknown_radius / res) * res * res
    robot_xy = cell_to_world(rr, rc)

    ys, xs = np.nonzero(labels)
    lab = labels[ys, xs]
    order = np.argsort(lab, kind="stable")
    ys, xs, lab = ys[order], xs[order], lab[order]
    bounds = np.searchsorted(lab, np.arange(1, count + 1))
    min_cells = cfg.min_frontier_cells
    for k in range(1, count):
        sl = slice(bounds[k - 1], bounds[k])
        cy, cx = centroids[k][1], centroids[k][0]
        j = int(np.argmin((ys[sl] - cy) ** 2 + (xs[sl] - cx) ** 2))
        cell = (int(ys[sl][j]), int(xs[sl][j]))
        if comp is not None and (clearance[cell] < cfg.frontier_obstacle_clearance
                                 or int(comp[cell]) != robot_label or not traversable[cell]):
            # a doorway seen at a slant: its frontier hugs the door frame, so the cell nearest the
            # centroid is too near an obstacle (or in its inflation); the cluster's own cells
            # that are clear and reachable, if any, are as good a goal: take the one nearest
            # the centroid
            cy_, cx_ = ys[sl], xs[sl]
            ok = ((clearance[cy_, cx_] >= cfg.frontier_obstacle_clearance)
                  & (comp[cy_, cx_] == robot_label) & traversable[cy_, cx_])
            if ok.any():
                k_ = np.nonzero(ok)[0]
                j = int(k_[np.argmin((cy_[k_] - cy) ** 2 + (cx_[k_] - cx) ** 2)])
                cell = (int(cy_[j]), int(cx_[j]))
        goal = cell_to_world(*cell)
        size = int(stats[k, cv2.CC_STAT_AREA])
        dist = math.hypot(goal[0] - robot_xy[0], goal[1] - robot_xy[1])
        reason = None
        if size < min_cells:
            reason = "too_small"
        elif dist < cfg.frontier_min_robot_dist:
            reason = "too_close"
        elif clearance[cell] < cfg.frontier_obstacle_clearance:
            reason = "near_obstacle"
        elif comp is None or int(comp[cell]) != robot_label or not traversable[cell]:
            reason = "unreachable"
        elif blacklist is not None and blacklist.contains(goal):
            reason = "blacklisted"
        if reason is not None:
            report.rejected.append(RejectedFrontier(cell, goal, size, reason))
            continue
        area = float(unknown_area[cell])
        score = area / max(dist, res)
        near = sighting is not None and math.hypot(goal[0] - sighting[0], goal[1] - sighting[1]) \
            <= cfg.sighting_radius
        if near:
            score *= cfg.sighting_bonus
        report.frontiers.append(Frontier(cell, goal, size, area, dist, score, near))
    report.frontiers.sort(key=lambda f: (-f.score, f.distance, f.goal_cell))
    return report


#: at a re-choice the frontier being driven to is kept unless another scores this many times more
SWITCH_FACTOR = 1.5
#: the frontier within this distance (m) of the goal being driven to is that goal's (a cluster's
#: goal cell shifts as the map grows around it)
SAME_FRONTIER = 0.5


def prefer_current(frontiers: list[Frontier], current: tuple[float, float] | None,
                   factor: float = SWITCH_FACTOR, radius: float = SAME_FRONTIER) -> list[Frontier]:
    """``frontiers`` (best first) with the goal being driven to (``current``) first while its
    cluster is still a frontier and no other outscores it ``factor`` times; kept at ``current``
    itself, so the progress timer (:meth:`FrontierBlacklist.pursue`) runs on.

    Why: exploration re-chooses every few seconds, and two frontiers whose scores cross as the
    robot moves between them were chosen by turns, each choice turning the robot back, for the
    last 300 s of a search (navigation random world 15, knobs on: a timeout 4.2 m from the
    banana). A new choice must be clearly better than the one in hand."""
    if current is None or not frontiers:
        return frontiers
    near = [(math.hypot(f.goal[0] - current[0], f.goal[1] - current[1]), i) for i, f in enumerate(frontiers)]
    d, i = min(near)
    if d > radius or frontiers[0].score > factor * frontiers[i].score:
        return frontiers
    kept = replace(frontiers[i], goal=(float(current[0]), float(current[1])))
    return [kept, *frontiers[:i], *frontiers[i + 1:]]


def _disk_sum(mask: np.ndarray, radius_cells: float) -> np.ndarray:
    """Per cell, how many ``mask`` cells lie within ``radius_cells`` (a disk correlation)."""
    k = int(math.floor(radius_cells))
    yy, xx = np.mgrid[-k:k + 1, -k:k + 1]
    disk = ((xx * xx + yy * yy) <= radius_cells * radius_cells + 1e-9).astype(np.float32)
    return cv2.filter2D(mask.astype(np.float32), -1, disk, borderType=cv2.BORDER_CONSTANT)


@dataclass
class _Pursuit:
    goal: tuple[float, float]
    since: float
    best_distance: float


class FrontierBlacklist:
    """Frontiers that made no progress within ``frontier_timeout`` are blacklisted.

    The navigator calls :meth:`pursue` when it sets out for a frontier goal and
    :meth:`update` with the robot's distance to it as it drives; progress means
    getting ``frontier_progress`` metres nearer than the best distance so far,
    which restarts the timer. A pursuit that times out blacklists its goal (and
    every goal within ``frontier_blacklist_radius`` of it), so exploration does
    not keep returning to a frontier it cannot reach — a doorway too narrow for
    the robot, a goal the reactive check keeps refusing. Time is injected.
    """

    def __init__(self, cfg: Mapping) -> None:
        cfg = section(cfg)
        self.timeout = cfg.frontier_timeout
        self.progress = cfg.frontier_progress
        self.radius = cfg.frontier_blacklist_radius
        self.entries: list[dict] = []
        self._pursuit: _Pursuit | None = None

    def pursue(self, goal: tuple[float, float], now: float, distance: float) -> None:
        """Start timing progress towards ``goal`` (a new goal restarts the timer)."""
        if self._pursuit is None or self._pursuit.goal != tuple(goal):
            self._pursuit = _Pursuit(tuple(goal), now, distance)

    def update(self, now: float, distance: float) -> bool:
        """Report the distance to the pursued goal; True when the goal was just blacklisted."""
        p = self._pursuit
        if p is None:
            return False
        if distance <= p.best_distance - self.progress:
            p.best_distance = distance
            p.since = now
            return False
        if now - p.since >= self.timeout:
            self.add(p.goal, now, f"no progress for {self.timeout:g} s")
            self._pursuit = None
            return True
        return False

    def add(self, goal: tuple[float, float], now: float, reason: str) -> None:
        """Blacklist ``goal`` directly (e.g. after the planner failed for it)."""
        self.entries.append({"x": goal[0], "y": goal[1], "since": now, "reason": reason})

    def release(self) -> None:
        """Stop timing (goal reached, exploration paused or cancelled)."""
        self._pursuit = None

    def contains(self, goal: tuple[float, float]) -> bool:
        return any(math.hypot(goal[0] - e["x"], goal[1] - e["y"]) <= self.radius for e in self.entries)

    def to_list(self) -> list[dict]:
        return [dict(e) for e in self.entries]


def frontiers_of(grid, pose, cfg: Mapping, *, blacklist: FrontierBlacklist | None = None,
                 sighting: tuple[float, float] | None = None) -> FrontierReport:
    """:func:`find_frontiers` on an :class:`~fetchd.navigation.grid.OccupancyGrid` seen from ``pose``."""
    snap = grid.snapshot()
    return find_frontiers(snap.free(), snap.unknown(), snap.occupied(), grid.world_to_cell(pose.x, pose.y),
                          cfg, cell_to_world=grid.cell_to_world, blacklist=blacklist, sighting=sighting)
