"""Synthetic rooms, virtual laser scans and drifting odometry for the localisation tests.

A room is a set of wall segments; a scan is the ray cast from a true pose over
the camera's narrow field of view (or all round), with seeded range noise, in
the robot frame — what the navigator hands the localiser. Odometry is the true
motion integrated with the simulator's fault model (fetchd/sim_driver/base.py):
wheel travel reads ``1 + scale`` times the truth, so distance *and* turning do,
and heading gains ``drift`` radians per metre driven.
"""

from __future__ import annotations

import math

import numpy as np

from fetchd.drivers.types import Pose2D, wrap_angle


def box(cx: float, cy: float, w: float, h: float) -> list[tuple[float, float, float, float]]:
    x0, x1, y0, y1 = cx - w / 2, cx + w / 2, cy - h / 2, cy + h / 2
    return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]


def room(x0: float, y0: float, x1: float, y1: float, boxes=()) -> np.ndarray:
    """Segments (M, 4) of a rectangular room's walls plus the given boxes ``(cx, cy, w, h)``."""
    segs = box((x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0)
    for b in boxes:
        segs += box(*b)
    return np.array(segs, dtype=np.float64)


def furnished_room() -> np.ndarray:
    """A 6 x 6 m room with furniture: the square test drives (0, 0) -> (4, 0) -> (4, 4) -> (0, 4)."""
    return room(-1.0, -1.0, 5.0, 5.0, boxes=[
        (2.0, 2.0, 0.8, 0.5), (5.0, 2.0, 0.6, 1.2), (-1.0, 3.0, 0.8, 0.6), (2.5, 5.0, 1.2, 0.6),
        (1.0, -1.0, 0.6, 0.6), (3.2, -0.6, 0.4, 0.3), (4.6, 4.6, 0.5, 0.5), (-0.6, 0.8, 0.3, 0.5)])


def scan(segments: np.ndarray, pose: Pose2D, fov_deg: float = 70.0, rays: int = 160, max_range: float = 4.0,
         min_range: float = 0.3, noise: float = 0.01, rng: np.random.Generator | None = None) -> np.ndarray:
    """The points (N, 2) in the robot frame where rays from ``pose`` first hit a segment.

    ``fov_deg`` of 360 casts all round; rays that hit nothing within ``max_range`` give no point.
    """
    if fov_deg >= 360.0:
        bearings = np.linspace(-math.pi, math.pi, rays, endpoint=False)
    else:
        half = math.radians(fov_deg) / 2
        bearings = np.linspace(-half, half, rays)
    world = pose.theta + bearings
    d = np.stack([np.cos(world), np.sin(world)], axis=1)              # (R, 2)
    p, e = segments[:, :2], segments[:, 2:] - segments[:, :2]          # (M, 2)
    o = np.array([pose.x, pose.y])
    cross = lambda a, b: a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    denom = cross(d[:, None, :], e[None, :, :])                         # (R, M)
    po = (p - o)[None, :, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross(po, e[None, :, :]) / denom
        u = cross(po, d[:, None, :]) / denom
    valid = (np.abs(denom) > 1e-12) & (t > 1e-6) & (u >= 0) & (u <= 1)
    t = np.where(valid, t, np.inf).min(axis=1)
    hit = (t >= min_range) & (t <= max_range)
    r = t[hit]
    if rng is not None and noise > 0:
        r = r + rng.normal(0.0, noise, size=r.shape)
    return np.stack([r * np.cos(bearings[hit]), r * np.sin(bearings[hit])], axis=1)


def square_path(side: float = 4.0, laps: int = 2, speed: float = 0.4, turn_rate: float = 0.8,
                rate: float = 5.0, spin_first: bool = True) -> list[Pose2D]:
    """True poses at the camera rate along a square driven counter-clockwise from (0, 0) heading +x:
    a 360° spin in place first (as the robot does on arrival), straight sides, turns in place."""
    poses = [Pose2D(0.0, 0.0, 0.0)]
    step_turn = turn_rate / rate
    step_go = speed / rate

    def turn(angle: float) -> None:
        n = max(1, int(math.ceil(abs(angle) / step_turn)))
        last = poses[-1]
        for k in range(1, n + 1):
            poses.append(Pose2D(last.x, last.y, wrap_angle(last.theta + angle * k / n)))

    def go(distance: float) -> None:
        n = max(1, int(math.ceil(distance / step_go)))
        last = poses[-1]
        c, s = math.cos(last.theta), math.sin(last.theta)
        for k in range(1, n + 1):
            poses.append(Pose2D(last.x + c * distance * k / n, last.y + s * distance * k / n, last.theta))

    if spin_first:
        turn(2 * math.pi - 1e-9)
    for _ in range(laps):
        for _ in range(4):
            go(side)
            turn(math.pi / 2)
    return poses


def drifted_odometry(truth: list[Pose2D], scale: float = 0.03, drift_deg_per_m: float = 2.0) -> list[Pose2D]:
    """Odometry integrated from the true motion with a distance scale error and heading drift per metre."""
    drift = math.radians(drift_deg_per_m)
    odom = [truth[0]]
    for a, b in zip(truth, truth[1:]):
        c, s = math.cos(a.theta), math.sin(a.theta)
        dx, dy = b.x - a.x, b.y - a.y
        fwd, side = c * dx + s * dy, -s * dx + c * dy
        dth = wrap_angle(b.theta - a.theta)
        dist = math.hypot(fwd, side)
        o = odom[-1]
        th_mid = o.theta + dth * (1 + scale) / 2
        cm, sm = math.cos(th_mid), math.sin(th_mid)
        f, l = fwd * (1 + scale), side * (1 + scale)
        odom.append(Pose2D(o.x + cm * f - sm * l, o.y + sm * f + cm * l,
                           wrap_angle(o.theta + dth * (1 + scale) + drift * dist)))
    return odom


def pose_error(a: Pose2D, b: Pose2D) -> tuple[float, float]:
    """Position error (m) and absolute heading error (rad) between two poses."""
    return math.hypot(a.x - b.x, a.y - b.y), abs(wrap_angle(a.theta - b.theta))


def drive(localiser, truth: list[Pose2D], odom: list[Pose2D], segments: np.ndarray, fov_deg: float = 70.0,
          rays: int = 160, seed: int = 7, rate: float = 5.0):
    """Feed ``localiser`` a scan rendered from each true pose with the odometry pose beside it;
    the updates and the corrected poses, one per frame."""
    rng = np.random.default_rng(seed)
    updates = []
    for k, (t, o) in enumerate(zip(truth, odom)):
        updates.append(localiser.update(o, scan(segments, t, fov_deg, rays, rng=rng), k / rate))
    return updates, [u.pose for u in updates]


def ate(estimate: list[Pose2D], truth: list[Pose2D]) -> tuple[float, float]:
    """Absolute trajectory error, RMSE and max (m); both trajectories start in the same frame."""
    err = np.array([math.hypot(a.x - b.x, a.y - b.y) for a, b in zip(estimate, truth)])
    return float(np.sqrt(np.mean(err ** 2))), float(err.max())
