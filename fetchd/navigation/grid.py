"""The occupancy grid: log-odds per cell, built from depth frames, with a certainty rule.

The grid starts as ``grid_size`` × ``grid_size`` cells of ``resolution``
metres, axis-aligned with the world frame and centred on the start pose. The
robot does not know how big the home is, and a robot starting in a corner room
of a 15 m home would otherwise map only half of it: whenever a frame's rays
reach past an edge, the grid **grows** on that side in steps of
``grid_grow_step`` cells (kept square, cell-aligned, so nothing already mapped
moves), up to ``grid_max_size`` cells a side. Row index
grows with world *y*, column index with world *x*; cell ``(r, c)`` covers
``[x0 + c·res, x0 + (c+1)·res) × [y0 + r·res, y0 + (r+1)·res)``.

Each frame updates a cell at most once (set semantics): a cell hit by any ray of
the frame gains ``log_odds_hit``; a cell only passed through gains
``log_odds_miss``. That makes an update independent of ray order (so the
vectorised integration and a per-ray reference agree exactly) and stops a
frame's many near-camera rays from erasing an obstacle in one go. Log-odds are
clamped to ``±log_odds_limit`` so the map can change its mind when furniture
moves.

**Two-viewpoint rule.** Clutter, depth noise and misregistration make single
hits unreliable (the original robot's mapped mode drowned in them). A cell is
*certain* only once it has been hit from two significantly different
viewpoints: the first hit stores the camera's position and the bearing from the
cell to it; a later hit certifies the cell when its bearing differs by at least
``min_viewpoint_angle_deg`` or its camera stood at least
``min_viewpoint_baseline`` metres from the first one. Rotating in place gives one
viewpoint per cell however many frames see it, which is the point.

The grid also keeps the cells the robot's own footprint has swept
(:meth:`mark_swept`): the floor within ``ray_min`` of the camera is never
observed, yet the robot has just stood on it, so it is known free. And it keeps
the *trail* of cells its centre has passed through: a doorway the robot drove
through is one it can drive through, even when a few stray hits on the door
frame later grow, once inflated, across the gap — without the trail the map
would shut the robot in the room it just entered (seen in the simulator).

And it keeps, per cell, the *nearest view*: the least distance from the camera
at which any ray passed through or ended in it (:meth:`seen_within`). A map
that is "explored" from across the room has not been searched for something
that must be seen from near: a bin's AprilTag is about 18 px across at 2.7 m on
a 320-px camera, and floor seen only from farther was never looked at for it.

Thread-safety: :meth:`integrate` (which may grow the arrays) and
:meth:`snapshot` hold a lock, so the navigator thread can integrate while the
socket thread draws the map. Everything else (cell lookups, planning) runs on
the navigator thread, which is also the only one that grows the grid.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Mapping

import logging

import cv2
import numpy as np

from ..drivers.types import Pose2D, RGBDFrame
from . import raycast
from .lines import clip_segments, draw_segments, to_cells
from .params import section

log = logging.getLogger(__name__)

#: trail points further apart than this (m) are not joined (an odometry jump, not a drive)
TRAIL_MAX_STEP = 0.5


@dataclass(frozen=True)
class IntegrationStats:
    """What one frame did to the grid (for logs and benchmarks)."""

    rays: int
    hits: int
    cells_hit: int
    cells_freed: int
    cells_certified: int


@dataclass(frozen=True)
class GridSnapshot:
    """A consistent copy of the grid's state, safe to use on another thread."""

    log_odds: np.ndarray
    certain: np.ndarray
    origin: Pose2D
    x0: float               # world coordinates of cell (0, 0)'s lower-left corner
    y0: float
    resolution: float
    occupied_log_odds: float
    free_log_odds: float

    @property
    def size(self) -> int:
        return self.log_odds.shape[0]

    def occupied(self) -> np.ndarray:
        return self.log_odds >= self.occupied_log_odds

    def free(self) -> np.ndarray:
        return self.log_odds <= self.free_log_odds

    def unknown(self) -> np.ndarray:
        return ~(self.occupied() | self.free())

    def certain_mask(self) -> np.ndarray:
        return self.certain & self.occupied()


class OccupancyGrid:
    """Log-odds occupancy grid centred on the start pose; see the module docstring."""

    def __init__(self, cfg: Mapping, origin: Pose2D = Pose2D()) -> None:
        cfg = section(cfg)
        self.cfg = cfg
        self.size = cfg.grid_size
        self.max_size = max(cfg.grid_max_size, self.size)
        self.grow_step = cfg.grid_grow_step
        self.resolution = cfg.resolution
        self.origin = Pose2D(origin.x, origin.y, 0.0)
        half = self.size * self.resolution / 2.0
        #: world coordinates of the grid's lower-left corner (cell (0, 0)'s corner)
        self.x0 = self.origin.x - half
        self.y0 = self.origin.y - half
        self._hit = cfg.log_odds_hit
        self._miss = cfg.log_odds_miss
        self._limit = cfg.log_odds_limit
        self._occ = cfg.occupied_log_odds
        self._free = cfg.free_log_odds
        self._min_angle = math.radians(cfg.min_viewpoint_angle_deg)
        self._min_baseline = cfg.min_viewpoint_baseline
        n = self.size * self.size
        self.log_odds = np.zeros((self.size, self.size), dtype=np.float64)
        self.certain = np.zeros((self.size, self.size), dtype=bool)
        self.swept = np.zeros((self.size, self.size), dtype=bool)
        self.trail = np.zeros((self.size, self.size), dtype=np.uint8)
        self.nearest_view = np.full((self.size, self.size), np.inf, dtype=np.float32)
        self._trail_last: tuple[float, float] | None = None
        self._swept_kernel = disk_kernel(cfg.robot_radius / self.resolution).astype(bool)
        # first-hit viewpoint per cell (flat): camera x, y and bearing cell -> camera; NaN: never hit
        self._view_x = np.full(n, np.nan)
        self._view_y = np.full(n, np.nan)
        self._view_bearing = np.full(n, np.nan)
        self._lock = threading.Lock()

    # -- coordinates --------------------------------------------------------------
    def world_to_cell(self, x, y):
        """(row, col) of the cell holding world point(s) ``(x, y)``; may lie outside the grid."""
        col = np.floor((np.asarray(x, dtype=np.float64) - self.x0) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y, dtype=np.float64) - self.y0) / self.resolution).astype(np.int64)
        if col.ndim == 0:
            return int(row), int(col)
        return row, col

    def cell_to_world(self, row, col):
        """World (x, y) of the centre of cell(s) ``(row, col)``."""
        x = self.x0 + (np.asarray(col, dtype=np.float64) + 0.5) * self.resolution
        y = self.y0 + (np.asarray(row, dtype=np.float64) + 0.5) * self.resolution
        if x.ndim == 0:
            return float(x), float(y)
        return x, y

    def in_bounds(self, row, col):
        row, col = np.asarray(row), np.asarray(col)
        ok = (row >= 0) & (row < self.size) & (col >= 0) & (col < self.size)
        return bool(ok) if ok.ndim == 0 else ok

    # -- integration --------------------------------------------------------------
    def integrate(self, frame: RGBDFrame, pose: Pose2D) -> IntegrationStats:
        """Add one frame, captured when the robot stood at ``pose`` (look it up at ``frame.stamp``).

        The rays' clearing segments (see :mod:`~fetchd.navigation.raycast`) are
        clipped to the grid and drawn, all in one OpenCV call, into a per-frame
        mask of passed cells; hit cells are marked from the rays' end points.
        """
        return self.integrate_rays(raycast.cast(frame, pose, self.cfg))

    def integrate_rays(self, rays: "raycast.RaySegments") -> IntegrationStats:
        """Add one frame's classified rays, already in world coordinates (see :meth:`integrate`)."""
        v = rays.valid
        if v.any():
            xs = np.concatenate((rays.ax[v], rays.bx[v]))
            ys = np.concatenate((rays.ay[v], rays.by[v]))
            with self._lock:
                self._cover(float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max()))
        n, res = self.size, self.resolution
        ok, ar, ac, br, bc = clip_segments((rays.ay[v] - self.y0) / res, (rays.ax[v] - self.x0) / res,
                                           (rays.by[v] - self.y0) / res, (rays.bx[v] - self.x0) / res, n)
        r0, c0 = to_cells(ar[ok], ac[ok], n)
        r1, c1 = to_cells(br[ok], bc[ok], n)
        # neighbouring rays often start and end in the same cells; a segment drawn twice adds
        # nothing under the per-frame set semantics, so draw each distinct one once (~3x fewer)
        _, first = np.unique((r0 * n + c0) * (n * n) + (r1 * n + c1), return_index=True)
        passed = np.zeros((n, n), dtype=np.uint8)
        draw_segments(passed, r0[first], c0[first], r1[first], c1[first])

        hr = np.floor((rays.by[rays.hit] - self.y0) / res).astype(np.int64)
        hc = np.floor((rays.bx[rays.hit] - self.x0) / res).astype(np.int64)
        hin = (hr >= 0) & (hr < n) & (hc >= 0) & (hc < n)
        hit_idx = np.unique(hr[hin] * n + hc[hin])
        passed_flat = passed.reshape(-1)
        passed_flat[hit_idx] = 0
        freed = passed.astype(bool)
        with self._lock:
            self.log_odds[freed] += self._miss
            flat = self.log_odds.reshape(-1)
            flat[hit_idx] += self._hit
            np.clip(self.log_odds, -self._limit, self._limit, out=self.log_odds)
            certified = self._apply_viewpoints(hit_idx, rays.cam_x, rays.cam_y)
            self._note_views(np.union1d(np.flatnonzero(passed_flat), hit_idx), rays.cam_x, rays.cam_y)
        return IntegrationStats(rays=int(rays.valid.size), hits=int(rays.hit.sum()),
                                cells_hit=int(hit_idx.size), cells_freed=int(np.count_nonzero(passed)),
                                cells_certified=certified)

    def _cover(self, xmin: float, ymin: float, xmax: float, ymax: float) -> None:
        """Grow the grid (under the lock) so it holds the box, within ``max_size``; see the module docstring."""
        n, res, step = self.size, self.resolution, self.grow_step
        need = [max(0.0, (self.x0 - xmin) / res), max(0.0, (xmax - self.x0) / res - n),   # left, right
                max(0.0, (self.y0 - ymin) / res), max(0.0, (ymax - self.y0) / res - n)]   # bottom, top
        grow = [int(math.ceil(d / step)) * step for d in need]
        if not any(grow) or n >= self.max_size:
            return
        allowed = self.max_size - n
        while (excess := max(grow[0] + grow[1], grow[2] + grow[3]) - allowed) > 0:
            i = max(range(4), key=lambda k: grow[k])          # trim the widest side first
            grow[i] -= min(excess, grow[i])
        extra = max(grow[0] + grow[1], grow[2] + grow[3])
        # stay square: the axis that needs less grows on its needier side (its right/top when neither)
        for lo, hi in ((0, 1), (2, 3)):
            short = extra - grow[lo] - grow[hi]
            grow[lo if grow[lo] > grow[hi] else hi] += short
        left, right, bottom, top = grow
        pad = ((bottom, top), (left, right))
        self.log_odds = np.pad(self.log_odds, pad)
        self.certain = np.pad(self.certain, pad)
        self.swept = np.pad(self.swept, pad)
        self.trail = np.pad(self.trail, pad)
        self.nearest_view = np.pad(self.nearest_view, pad, constant_values=np.inf)
        self._view_x, self._view_y, self._view_bearing = (
            np.pad(a.reshape(n, n), pad, constant_values=np.nan).reshape(-1)
            for a in (self._view_x, self._view_y, self._view_bearing))
        self.size = n + extra
        self.x0 -= left * res
        self.y0 -= bottom * res
        log.info("occupancy grid grew to %d x %d cells (%.1f m a side)", self.size, self.size, self.size * res)

    def mark_swept(self, x: float, y: float) -> None:
        """The robot's footprint at world ``(x, y)`` (radius ``robot_radius``) is known free floor,
        and the line its centre took from the last call is part of its trail."""
        r, c = self.world_to_cell(x, y)
        last, self._trail_last = self._trail_last, (x, y)
        if last is not None and math.hypot(x - last[0], y - last[1]) <= TRAIL_MAX_STEP:
            r0, c0 = self.world_to_cell(*last)
            if self.in_bounds(r0, c0) and self.in_bounds(r, c):
                # 4-connected: A* steps diagonally only past a free side cell, so an 8-connected
                # diagonal trail through the inflation would be one it cannot follow
                cv2.line(self.trail, (c0, r0), (c, r), 1, 1, cv2.LINE_4)
        k = self._swept_kernel.shape[0] // 2
        n = self.size
        r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, n), max(c - k, 0), min(c + k + 1, n)
        if r0 >= r1 or c0 >= c1:
            return
        self.swept[r0:r1, c0:c1] |= self._swept_kernel[r0 - (r - k):r1 - (r - k), c0 - (c - k):c1 - (c - k)]

    def mark_obstacles(self, xs: np.ndarray, ys: np.ndarray) -> int:
        """Hold the world points ``(xs, ys)`` as certain obstacles; returns how many cells that
        newly made occupied.

        For what the reactive check stopped the robot at: depth nearer the camera than
        ``ray_min`` never reaches the grid, so a plan from where the robot stands runs straight
        back into it. Backing up (which brings it into range) was the only cure, and where the
        map showed something behind, the robot stood planning into it and stopping every
        0.3 s until the job timed out (random world 13, knobs on). The log-odds go to the
        limit: a low table top is also cleared by the rays that pass over it to the floor
        beyond, and one hit's worth went in a frame or two; rays passing through for about two
        seconds still clear a thing that moved (a person)."""
        r, c = self.world_to_cell(np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64))
        r, c = np.atleast_1d(r), np.atleast_1d(c)
        inside = self.in_bounds(r, c)
        if not np.any(inside):
            return 0
        r, c = np.divmod(np.unique(r[inside] * self.size + c[inside]), self.size)
        with self._lock:
            newly = int(np.count_nonzero(self.log_odds[r, c] < self._occ))
            self.log_odds[r, c] = self._limit
            self.certain[r, c] = True
        return newly

    def _note_views(self, idx: np.ndarray, cam_x: float, cam_y: float) -> None:
        """Lower the nearest-view distance of the cells ``idx`` (flat, distinct) seen from the camera."""
        if idx.size == 0:
            return
        r, c = np.divmod(idx, self.size)
        wx, wy = self.cell_to_world(r, c)
        flat = self.nearest_view.reshape(-1)
        flat[idx] = np.minimum(flat[idx], np.hypot(wx - cam_x, wy - cam_y))

    def _apply_viewpoints(self, hit_idx: np.ndarray, cam_x: float, cam_y: float) -> int:
        """Record first-hit viewpoints; certify cells hit again from a different one."""
        if hit_idx.size == 0:
            return 0
        r, c = np.divmod(hit_idx, self.size)
        wx, wy = self.cell_to_world(r, c)
        bearing = np.arctan2(cam_y - wy, cam_x - wx)
        first = np.isnan(self._view_bearing[hit_idx])
        fi = hit_idx[first]
        self._view_x[fi] = cam_x
        self._view_y[fi] = cam_y
        self._view_bearing[fi] = bearing[first]
        again = ~first
        ai = hit_idx[again]
        dtheta = np.abs(np.angle(np.exp(1j * (bearing[again] - self._view_bearing[ai]))))
        baseline = np.hypot(cam_x - self._view_x[ai], cam_y - self._view_y[ai])
        differs = (dtheta >= self._min_angle) | (baseline >= self._min_baseline)
        flat = self.certain.reshape(-1)
        newly = ai[differs & ~flat[ai]]
        flat[newly] = True
        return int(newly.size)

    # -- queries --------------------------------------------------------------------
    def occupied(self) -> np.ndarray:
        """Cells whose log-odds reach ``occupied_log_odds`` (one hit suffices by default)."""
        return self.log_odds >= self._occ

    def free(self) -> np.ndarray:
        """Cells whose log-odds fall to ``free_log_odds`` (seen through at least once by default)."""
        return self.log_odds <= self._free

    def unknown(self) -> np.ndarray:
        """Neither occupied nor free: never observed, or observed with conflicting evidence."""
        return ~(self.occupied() | self.free())

    def certain_mask(self) -> np.ndarray:
        """Occupied cells certified by the two-viewpoint rule."""
        return self.certain & self.occupied()

    def seen_within(self, distance: float) -> np.ndarray:
        """Cells some ray passed through or ended in from within ``distance`` (m) of the camera."""
        return self.nearest_view <= distance

    def enclosed_unknown_area(self) -> float:
        """Unknown floor (m²) inside the convex hull of everything seen: what a search that ends
        "not found" left unexplored within the home's outer walls (a good one leaves little)."""
        known = ~self.unknown()
        rr, cc = np.nonzero(known)
        if rr.size < 3:
            return 0.0
        hull = cv2.convexHull(np.stack((cc, rr), axis=1).astype(np.int32))
        inside = np.zeros(self.log_odds.shape, dtype=np.uint8)
        cv2.fillConvexPoly(inside, hull, 1)
        unknown = inside.astype(bool) & self.unknown() & ~self.swept
        return float(np.count_nonzero(unknown)) * self.resolution ** 2

    def inflated(self, radius: float | None = None, certain_only: bool = False) -> np.ndarray:
        """Obstacles grown by ``radius`` metres (default ``robot_radius``): where the robot's centre may not go.

        ``certain_only`` inflates only certified obstacles, for a planner that
        trusts the reactive depth check with single-viewpoint clutter.
        """
        radius = self.cfg.robot_radius if radius is None else float(radius)
        obstacles = self.certain_mask() if certain_only else self.occupied()
        return inflate(obstacles, radius / self.resolution)

    def snapshot(self) -> GridSnapshot:
        """A copy of the state, consistent even while another thread integrates."""
        with self._lock:
            return GridSnapshot(self.log_odds.copy(), self.certain.copy(), self.origin, self.x0, self.y0,
                                self.resolution, self._occ, self._free)


def disk_kernel(radius_cells: float) -> np.ndarray:
    """A filled disk of cells whose centres lie within ``radius_cells`` of the centre cell's."""
    k = int(math.floor(radius_cells))
    yy, xx = np.mgrid[-k:k + 1, -k:k + 1]
    return ((xx * xx + yy * yy) <= radius_cells * radius_cells + 1e-9).astype(np.uint8)


def inflate(obstacles: np.ndarray, radius_cells: float) -> np.ndarray:
    """Every cell whose centre lies within ``radius_cells`` of an obstacle cell's centre."""
    if radius_cells < 1.0:
        return obstacles.copy()
    grown = cv2.dilate(obstacles.astype(np.uint8), disk_kernel(radius_cells),
                       borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return grown.astype(bool)
