"""Analytic RGB-D frames of objects on a floor or a table, for tests and benchmarks of grasp planning.

Why not :mod:`.synthetic`: its boxes are axis-aligned, and a grasp planner
must be checked on a box turned to a known yaw, on cylinders and on hollow
cups. Here every object is exact ray casting in ``base_link`` (the robot at
the origin), so a test states where an object *is* — its yaw, its width, its
rim — and checks the plan against that, not against another implementation.

Primitives: :class:`Cuboid` (a box turned by ``yaw`` about its vertical axis,
standing on ``z``), :class:`Tube` (a vertical cylinder; with ``inner_radius``
a cup or bowl-like ring with a ``bottom``), :class:`Log` (a cylinder lying on
its side: a banana's girth, a can rolled over), a floor at z = 0. The render also
returns, per pixel, the index of the object hit (−1 for the floor or
nothing), from which :func:`object_box` gives the exact detection box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..description import DEFAULT, RobotDescription, camera_in_base
from ..drivers.types import Intrinsics, RGBDFrame

#: the simulator's colour camera: 640×480, fx = fy = 614 px
CAMERA = Intrinsics(640, 480, 614.0, 614.0, 319.5, 239.5)


@dataclass(frozen=True)
class Cuboid:
    """A box of ``length`` (along ``yaw``) × ``width`` × ``height`` whose bottom centre is (x, y, z)."""

    x: float
    y: float
    z: float
    length: float
    width: float
    height: float
    yaw: float = 0.0


@dataclass(frozen=True)
class Tube:
    """A vertical cylinder of ``radius`` and ``height`` standing at (x, y, z); with
    ``inner_radius`` > 0 it is hollow (a cup), its inside floor ``bottom`` above its base."""

    x: float
    y: float
    z: float
    radius: float
    height: float
    inner_radius: float = 0.0
    bottom: float = 0.0


@dataclass(frozen=True)
class Log:
    """A cylinder of ``radius`` and ``length`` lying on its side on ``z``, its axis horizontal
    along ``yaw``, centred over (x, y)."""

    x: float
    y: float
    z: float
    radius: float
    length: float
    yaw: float = 0.0


def _first(t: np.ndarray, ok: np.ndarray, best: np.ndarray, label: np.ndarray, k: int) -> None:
    hit = ok & (t > 1e-9) & (t < best)
    best[hit] = t[hit]
    label[hit] = k


def _cuboid(o: np.ndarray, d: np.ndarray, c: Cuboid) -> tuple[np.ndarray, np.ndarray]:
    cy, sy = math.cos(c.yaw), math.sin(c.yaw)
    rot = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])     # world → box frame
    ob = rot @ (o - np.array([c.x, c.y, c.z + c.height / 2]))
    db = d @ rot.T
    half = np.array([c.length, c.width, c.height]) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - ob) / db
        t2 = (half - ob) / db
    tnear = np.nanmax(np.minimum(t1, t2), axis=-1)
    tfar = np.nanmin(np.maximum(t1, t2), axis=-1)
    return tnear, (tnear <= tfar) & (tfar > 0)


def _cylinder_roots(o, d, cx, cy, r):
    ox, oy = o[0] - cx, o[1] - cy
    a = d[..., 0] ** 2 + d[..., 1] ** 2
    b = 2 * (ox * d[..., 0] + oy * d[..., 1])
    c = ox * ox + oy * oy - r * r
    disc = b * b - 4 * a * c
    ok = (disc >= 0) & (a > 1e-12)
    sq = np.sqrt(np.where(ok, disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        return (-b - sq) / (2 * a), (-b + sq) / (2 * a), ok


def _tube(o, d, tb: Tube, best, label, k) -> None:
    z0, z1 = tb.z, tb.z + tb.height

    def z_at(t):
        return o[2] + t * d[..., 2]

    def rho_at(t):
        return np.hypot(o[0] + t * d[..., 0] - tb.x, o[1] + t * d[..., 1] - tb.y)

    t_out, _, ok = _cylinder_roots(o, d, tb.x, tb.y, tb.radius)
    zo = z_at(t_out)
    _first(t_out, ok & (zo >= z0) & (zo <= z1), best, label, k)              # outer wall
    with np.errstate(divide="ignore", invalid="ignore"):
        t_top = (z1 - o[2]) / d[..., 2]
    r_top = rho_at(t_top)
    _first(t_top, (r_top <= tb.radius) & (r_top >= tb.inner_radius), best, label, k)   # rim / lid
    if tb.inner_radius > 0:
        zb = z0 + tb.bottom
        _, t_in, ok_in = _cylinder_roots(o, d, tb.x, tb.y, tb.inner_radius)
        zi = z_at(t_in)
        _first(t_in, ok_in & (zi >= zb) & (zi <= z1), best, label, k)        # inner wall, from inside
        with np.errstate(divide="ignore", invalid="ignore"):
            t_bot = (zb - o[2]) / d[..., 2]
        _first(t_bot, rho_at(t_bot) < tb.inner_radius, best, label, k)      # inside floor


def _log(o, d, lg: Log, best, label, k) -> None:
    cy, sy = math.cos(lg.yaw), math.sin(lg.yaw)
    rot = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])     # world → log frame (axis x)
    ol = rot @ (np.asarray(o, dtype=np.float64) - np.array([lg.x, lg.y, lg.z + lg.radius]))
    dl = d @ rot.T
    # the round surface: y² + z² = r² in the log frame (the axis is x), within the length
    swapped_o = np.array([ol[1], ol[2], ol[0]])
    swapped_d = np.stack([dl[..., 1], dl[..., 2], dl[..., 0]], axis=-1)
    t_in, _, ok = _cylinder_roots(swapped_o, swapped_d, 0.0, 0.0, lg.radius)
    _first(t_in, ok & (np.abs(ol[0] + t_in * dl[..., 0]) <= lg.length / 2), best, label, k)
    for end in (-lg.length / 2, lg.length / 2):                          # the flat ends
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (end - ol[0]) / dl[..., 0]
        r = np.hypot(ol[1] + t * dl[..., 1], ol[2] + t * dl[..., 2])
        _first(t, r <= lg.radius, best, label, k)


def render(objects, cam: np.ndarray, intr: Intrinsics = CAMERA, *, floor: bool = True,
           noise: float = 0.0, seed: int = 0, max_range: float = 4.0, stamp: float = 0.0
           ) -> tuple[RGBDFrame, np.ndarray]:
    """The frame a camera at ``cam`` (optical → base) sees of ``objects`` (and the floor),
    with Gaussian depth noise of ``noise`` metres; and the per-pixel object index (−1: none)."""
    u, v = np.meshgrid(np.arange(intr.width, dtype=np.float64), np.arange(intr.height, dtype=np.float64))
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)
    rot = np.asarray(cam, dtype=np.float64)[:3, :3]
    d = rays @ rot.T                                  # base-frame direction per pixel, optical z = 1
    o = np.asarray(cam, dtype=np.float64)[:3, 3]
    best = np.full(u.shape, np.inf)
    label = np.full(u.shape, -1, dtype=np.int64)
    if floor:
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = -o[2] / d[..., 2]
        _first(t_floor, d[..., 2] < 0, best, label, -1)
    for k, obj in enumerate(objects):
        if isinstance(obj, Cuboid):
            t, ok = _cuboid(o, d, obj)
            _first(t, ok, best, label, k)
        elif isinstance(obj, Tube):
            _tube(o, d, obj, best, label, k)
        elif isinstance(obj, Log):
            _log(o, d, obj, best, label, k)
        else:
            raise TypeError(f"unknown primitive {obj!r}")
    depth = np.where(best <= max_range, best, np.nan)   # optical z: rays have z = 1
    if noise > 0:
        depth = depth + np.random.default_rng(seed).normal(0.0, noise, depth.shape)
    depth = depth.astype(np.float32)
    shade = np.clip(230.0 - 60.0 * np.nan_to_num(depth, nan=3.0), 0, 255).astype(np.uint8)
    color = np.repeat(shade[..., None], 3, axis=-1)
    color[label >= 0, 0] = 200
    frame = RGBDFrame(color=color, depth=depth, intrinsics=intr, camera_pose=np.asarray(cam, dtype=np.float64),
                      stamp=stamp)
    return frame, label


def object_box(labels: np.ndarray, k: int = 0) -> tuple[float, float, float, float]:
    """The tight detection box (x1, y1, x2, y2, pixel edges) of object ``k`` in a label image."""
    vs, us = np.nonzero(labels == k)
    if us.size == 0:
        raise ValueError(f"object {k} is not visible")
    return (float(us.min()) - 0.5, float(vs.min()) - 0.5, float(us.max()) + 0.5, float(vs.max()) + 0.5)


def look_at(target, description: RobotDescription = DEFAULT) -> np.ndarray:
    """The head camera's optical → base pose with pan and tilt aimed at ``target`` (x, y, z)."""
    return camera_in_base(description.head, *head_angles(target, description))


def head_angles(target, description: RobotDescription = DEFAULT) -> tuple[float, float]:
    """Pan and tilt (rad) that aim the head camera's optical axis at ``target`` (x, y, z).

    Positive tilt looks up (the description's convention); a few fixed-point
    rounds account for the camera's offset from the tilt axis.
    """
    tx, ty, tz = (float(c) for c in target)
    head = description.head
    pan = math.atan2(ty - head.pan.origin[1], tx - head.pan.origin[0])
    tilt = 0.0
    for _ in range(5):
        cam = camera_in_base(head, pan, tilt)
        p = cam[:3, 3]
        # the optical axis (z) should point at the target: adjust tilt by the elevation error
        want = math.atan2(tz - p[2], math.hypot(tx - p[0], ty - p[1]))
        axis = cam[:3, 2]
        have = math.atan2(axis[2], math.hypot(axis[0], axis[1]))
        tilt += want - have
    return pan, tilt
