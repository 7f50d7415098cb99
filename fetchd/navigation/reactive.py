"""The reactive depth check: is something in the forward corridor, nearer than it should be?

The map can be stale (a person walks in, a chair was never seen) and vision
mode has no map at all, so every drive decision is also checked against the
latest depth frame. Depth points are taken to the base frame; those in the
obstacle height band (``obstacle_min_z`` .. ``obstacle_max_z``), ahead of the
base origin and within the robot's half-width (``robot_radius``) plus
``reactive_corridor_margin`` of its centre line form the corridor. The nearest
one's forward distance, measured from the base origin like every navigation
distance, is the *clearance*. Pixels inside ``exclude_box`` (the target's
detection box) are ignored, so approaching the target does not stop on the
target itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..drivers.types import RGBDFrame
from .params import section


#: corridor points within this (m) beyond the nearest one are what a reactive stop stopped at
NEAR_BAND = 0.1


@dataclass(frozen=True)
class Clearance:
    """Forward distance (m) to the nearest corridor obstacle (inf: none) and the verdict.

    ``near`` holds the base-frame (x, y) of the corridor points within NEAR_BAND of the
    nearest (2×K): what the robot stopped at, for the map to hold when the grid cannot
    (nearer the camera than ``ray_min``; see :meth:`.grid.OccupancyGrid.mark_obstacles`).
    """

    distance: float
    blocked: bool
    points: int
    near: np.ndarray = field(default_factory=lambda: np.zeros((2, 0)), compare=False, repr=False)


def _base_points(frame: RGBDFrame, exclude_box: Sequence[float] | None, stride: int) -> np.ndarray:
    """The frame's depth pixels on a ``stride`` lattice, outside ``exclude_box``, in the base frame (3×N)."""
    intr = frame.intrinsics
    depth = frame.depth[::stride, ::stride].astype(np.float64)
    vv, uu = np.mgrid[0:intr.height:stride, 0:intr.width:stride].astype(np.float64)
    keep = np.isfinite(depth) & (depth > 0.0)
    if exclude_box is not None:
        x1, y1, x2, y2 = exclude_box
        keep &= ~((uu >= x1) & (uu <= x2) & (vv >= y1) & (vv <= y2))
    d, uu, vv = depth[keep], uu[keep], vv[keep]
    pts = np.stack([(uu - intr.cx) / intr.fx * d, (vv - intr.cy) / intr.fy * d, d])
    m = frame.camera_pose
    return m[:3, :3] @ pts + m[:3, 3:4]


def forward_clearance(frame: RGBDFrame, cfg: Mapping, exclude_box: Sequence[float] | None = None,
                      stride: int = 4) -> Clearance:
    """Check ``frame`` (pixels on a ``stride`` lattice) against the forward corridor."""
    cfg = section(cfg)
    base = _base_points(frame, exclude_box, stride)
    half = cfg.robot_radius + cfg.reactive_corridor_margin
    band = (base[2] >= cfg.obstacle_min_z) & (base[2] <= cfg.obstacle_max_z)
    # points over the robot's own footprint are the robot (its arm, with the head tilted down)
    ahead = (base[0] > cfg.robot_radius) & (np.abs(base[1]) <= half) & band
    if not ahead.any():
        return Clearance(math.inf, False, 0)
    xs, ys = base[0][ahead], base[1][ahead]
    dist = float(xs.min())
    close = xs <= dist + NEAR_BAND
    return Clearance(dist, dist < cfg.reactive_stop_dist, int(ahead.sum()), np.stack((xs[close], ys[close])))


def travel_room(frame: RGBDFrame, cfg: Mapping, exclude_box: Sequence[float] | None = None,
                stride: int = 4) -> float:
    """How far (m) the round body (``robot_radius``) can drive straight ahead before it touches
    something in the obstacle band seen in ``frame``; inf when nothing is in its way.

    Why beside :func:`forward_clearance`: the corridor's nearest point less the radius is the
    room for a square front. Facing a table edge 25° off square, the corridor's corner meets the
    edge some centimetres before the round body would, and a grasp's creep stopped there left
    the banana 1° past the wrist's limit (simulator, random world 3). For a point at (x, y) ahead
    with |y| < r the disc touches it after x − √(r² − y²). Points no further ahead than the
    radius are the robot itself, as in the corridor (the camera looking down sees the robot's
    own front)."""
    cfg = section(cfg)
    base = _base_points(frame, exclude_box, stride)
    r = cfg.robot_radius
    x, y = base[0], base[1]
    band = (base[2] >= cfg.obstacle_min_z) & (base[2] <= cfg.obstacle_max_z)
    ahead = band & (x > r) & (np.abs(y) < r)
    if not ahead.any():
        return math.inf
    return float(np.min(x[ahead] - np.sqrt(r * r - y[ahead] ** 2)))


def overhang(frame: RGBDFrame, cfg: Mapping, above: float, stride: int = 4) -> float:
    """How near (m, forward from the base origin) something hangs over the front of the robot's
    own footprint higher than ``above`` — a table top the base has gone under, up to its edge — or
    inf when nothing does.

    Why apart from :func:`forward_clearance`: the corridor ignores depth over the footprint,
    which is the robot itself (its arm, with the head tilted down). That is only true up to the
    stowed arm's top; above it, over the front half of the footprint, it is something the base
    drove under, and the arm cannot unfold through it. The caller knows when the arm is
    stowed (``above`` its top) — navigating with an object in the carry pose, it is not.
    """
    cfg = section(cfg)
    base = _base_points(frame, None, stride)
    half = cfg.robot_radius + cfg.reactive_corridor_margin
    over = ((base[0] > 0.0) & (base[0] <= cfg.robot_radius) & (np.abs(base[1]) <= half)
            & (base[2] > above) & (base[2] <= cfg.obstacle_max_z))
    return float(base[0][over].min()) if over.any() else math.inf
