"""Depth frame → world-space rays, classified by the mapping rules.

A ray goes from the camera to the return of one sampled pixel. Sampled pixels
sit on equally spaced image columns and rows (``rays_per_frame`` in total, in
the image's aspect ratio). Each ray is classified by these rules, which the
grid then applies:

* **No information** — depth NaN, zero or negative (no return), or a return
  nearer than ``ray_min`` (too close to trust): the ray changes nothing. A
  missing return is *not* evidence of free space, so it never clears.
* **Obstacle hit** — a return within ``ray_max`` whose height is in
  ``[obstacle_min_z, obstacle_max_z]``: its cell is hit, the cells before it are
  free.
* **Clearing only** — every other ray: a floor return (below the band), a
  ceiling or table-underside return (above it), or a return beyond ``ray_max``.
  Such a ray frees the cells under the part of it that lies at or below
  ``obstacle_max_z`` and within ``ray_max``: up to the floor point for a ray
  that reaches the floor (any obstacle standing there would have blocked it),
  up to where it rises above the band for an upward ray (what lies under a table
  top is not seen), up to ``ray_max`` for a long one. A ray from a camera above
  the band clears only from where it descends into the band.

A segment's cells are its 8-connected Bresenham line, both ends included
(:mod:`~fetchd.navigation.lines`); an obstacle hit's own cell is never freed,
because in a frame a hit outranks any ray that passes (see ``grid``).

All arithmetic is elementwise float64 in a fixed order, and the camera pose's
heading is turned into ``cos``/``sin`` once with :mod:`math`, so that a per-ray
Python implementation of the same formulas (``bench/nav_grid.py``) lands every
ray in exactly the same cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ..drivers.types import Intrinsics, Pose2D, RGBDFrame
from .params import section


@lru_cache(maxsize=8)
def _pixels(width: int, height: int, rays_per_frame: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Row and column index of every sampled pixel (int and float), cached per image size."""
    cols, rows = sample_grid(Intrinsics(width, height, 1.0, 1.0, 0.0, 0.0), rays_per_frame)
    vi, ui = np.repeat(rows, cols.size), np.tile(cols, rows.size)
    for a in (vi, ui):
        a.setflags(write=False)
    return vi, ui, vi.astype(np.float64), ui.astype(np.float64)


def sample_grid(intr: Intrinsics, rays_per_frame: int) -> tuple[np.ndarray, np.ndarray]:
    """Equally spaced pixel columns and rows whose product is about ``rays_per_frame``."""
    w, h = intr.width, intr.height
    ncols = max(1, min(w, round(math.sqrt(rays_per_frame * w / h))))
    nrows = max(1, min(h, rays_per_frame // ncols))
    cols = np.array([(i * (w - 1)) // (ncols - 1) for i in range(ncols)] if ncols > 1 else [w // 2])
    rows = np.array([(i * (h - 1)) // (nrows - 1) for i in range(nrows)] if nrows > 1 else [h // 2])
    return cols.astype(np.int64), rows.astype(np.int64)


@dataclass(frozen=True)
class RaySegments:
    """World-space segments of the informative rays of one frame.

    ``ax, ay`` → ``bx, by``: the clearing segment of each ray (x, y in metres);
    ``hit``: whether the ray ends in an obstacle at ``(bx, by)``; ``valid``:
    whether the ray clears anything at all; ``cam_x, cam_y``: the camera.
    """

    ax: np.ndarray
    ay: np.ndarray
    bx: np.ndarray
    by: np.ndarray
    hit: np.ndarray
    valid: np.ndarray
    cam_x: float
    cam_y: float


def camera_world(frame: RGBDFrame, pose: Pose2D) -> tuple[float, float, float]:
    """The camera's world position for a frame captured at ``pose``."""
    t = frame.camera_pose
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    tx, ty, tz = float(t[0, 3]), float(t[1, 3]), float(t[2, 3])
    return pose.x + c * tx - s * ty, pose.y + s * tx + c * ty, tz


def cast(frame: RGBDFrame, pose: Pose2D, cfg: Any) -> RaySegments:
    """Classify the sampled rays of ``frame`` (captured at ``pose``) by the rules above;
    ``cfg`` is anything :func:`.params.section` takes."""
    cfg = section(cfg)
    intr = frame.intrinsics
    vi, ui, vv, uu = _pixels(intr.width, intr.height, cfg.rays_per_frame)
    d = frame.depth[vi, ui].astype(np.float64)
    with np.errstate(invalid="ignore"):
        present = np.isfinite(d) & (d > 0.0)
    uu, vv, d = uu[present], vv[present], d[present]

    xo = (uu - intr.cx) / intr.fx * d
    yo = (vv - intr.cy) / intr.fy * d
    zo = d
    rng = np.sqrt(xo * xo + yo * yo + zo * zo)
    near_ok = rng >= cfg.ray_min
    xo, yo, zo, rng = xo[near_ok], yo[near_ok], zo[near_ok], rng[near_ok]

    m = frame.camera_pose
    bx = m[0, 0] * xo + m[0, 1] * yo + m[0, 2] * zo + m[0, 3]
    by = m[1, 0] * xo + m[1, 1] * yo + m[1, 2] * zo + m[1, 3]
    pz = m[2, 0] * xo + m[2, 1] * yo + m[2, 2] * zo + m[2, 3]
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    px = pose.x + c * bx - s * by
    py = pose.y + s * bx + c * by
    cx, cy, cz = camera_world(frame, pose)

    zmin, zmax = cfg.obstacle_min_z, cfg.obstacle_max_z
    rmax = cfg.ray_max
    in_range = rng <= rmax
    hit = in_range & (pz >= zmin) & (pz <= zmax)
    t_end = np.where(in_range, 1.0, rmax / rng)
    dz = pz - cz
    with np.errstate(divide="ignore", invalid="ignore"):
        t_cross = (zmax - cz) / dz            # where the ray's height passes obstacle_max_z
    if cz <= zmax:
        t_a = np.zeros_like(rng)
        t_b = np.where(pz > zmax, np.minimum(t_end, t_cross), t_end)
        valid = np.ones(rng.shape, dtype=bool)
    else:
        descends = pz < zmax
        t_a = np.where(descends, t_cross, 0.0)
        t_b = t_end
        valid = descends & (t_a < t_b)
    t_b = np.where(hit, 1.0, t_b)
    ex, ey = px - cx, py - cy
    return RaySegments(ax=cx + t_a * ex, ay=cy + t_a * ey, bx=cx + t_b * ex, by=cy + t_b * ey,
                       hit=hit, valid=valid, cam_x=cx, cam_y=cy)


def transform(rays: RaySegments, pose: Pose2D) -> RaySegments:
    """Segments cast at the origin (robot frame: ``cast(frame, Pose2D(), cfg)``) placed at ``pose``.

    Localisation needs the frame's rays before it knows where the frame was
    taken (its scan is their obstacle hits); the grid then gets them at the
    corrected pose, and a loop closure re-places a keyframe's stored rays.
    """
    c, s = math.cos(pose.theta), math.sin(pose.theta)

    def place(x, y):
        return pose.x + c * x - s * y, pose.y + s * x + c * y

    ax, ay = place(rays.ax, rays.ay)
    bx, by = place(rays.bx, rays.by)
    cx, cy = place(rays.cam_x, rays.cam_y)
    return RaySegments(ax=ax, ay=ay, bx=bx, by=by, hit=rays.hit, valid=rays.valid,
                       cam_x=float(cx), cam_y=float(cy))


def thin(rays: RaySegments, resolution: float) -> RaySegments:
    """The informative rays with one per distinct (end cell, hit) at ``resolution`` — what a
    keyframe keeps for re-rendering (a frame's neighbouring rays mostly end in the same cells)."""
    v = rays.valid
    ax, ay, bx, by, hit = rays.ax[v], rays.ay[v], rays.bx[v], rays.by[v], rays.hit[v]
    key = np.stack((np.floor(ax / resolution), np.floor(ay / resolution), np.floor(bx / resolution),
                    np.floor(by / resolution), hit), axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    first.sort()
    keep = lambda a: a[first].astype(np.float32)   # noqa: E731 -- a keyframe stores thousands
    return RaySegments(ax=keep(ax), ay=keep(ay), bx=keep(bx), by=keep(by), hit=hit[first],
                       valid=np.ones(first.size, dtype=bool), cam_x=rays.cam_x, cam_y=rays.cam_y)
