"""Differential-drive odometry from the two axes' encoder positions (not from commands).

Why from position deltas: the ODrive's position estimate is the integral the
firmware keeps at its own loop rate, so summing its deltas loses nothing
between CAN frames, whereas integrating the velocity estimates would add up
every late or dropped frame as drift. Steps are taken on *pairs* of samples —
once both wheels have reported since the last step — so one wheel's update is
never integrated against the other's stale position (which would zig-zag the
heading by a wheel step over the track width each frame).

Signs: ``left_sign``/``right_sign`` turn an axis' rev into the wheel's forward
rev (a mirror-mounted motor turns backwards for forward motion).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

from ..types import Odometry, Pose2D, wrap_angle


@dataclass(frozen=True)
class WheelGeometry:
    """Wheel radius and track (from the robot description) and each axis' sign."""

    radius: float
    separation: float
    left_sign: int
    right_sign: int

    def wheel_rev_s(self, linear: float, angular: float) -> tuple[float, float]:
        """Axis velocities (rev/s, axis sense) for a body twist (m/s, rad/s)."""
        half = angular * self.separation / 2.0
        circ = 2.0 * math.pi * self.radius
        return (self.left_sign * (linear - half) / circ, self.right_sign * (linear + half) / circ)

    def twist(self, left_rev_s: float, right_rev_s: float) -> tuple[float, float]:
        """Body twist (m/s, rad/s) of axis velocities (rev/s, axis sense)."""
        circ = 2.0 * math.pi * self.radius
        vl, vr = self.left_sign * left_rev_s * circ, self.right_sign * right_rev_s * circ
        return (vl + vr) / 2.0, (vr - vl) / self.separation


class DiffDriveOdometry:
    """Pose integrated from paired wheel-position samples; velocities from the estimates."""

    def __init__(self, geometry: WheelGeometry, start_stamp: float) -> None:
        self.geometry = geometry
        self._lock = threading.Lock()
        self.reset(start_stamp)

    def reset(self, stamp: float) -> None:
        with self._lock:
            self._x = self._y = self._theta = 0.0
            self._linear = self._angular = 0.0
            self._stamp = stamp
            self._used: list[float | None] = [None, None]     # positions of the last step
            self._fresh: list[tuple[float, float, float] | None] = [None, None]  # (stamp, pos, vel)

    def sample(self, wheel: int, stamp: float, pos_rev: float, vel_rev_s: float) -> None:
        """One encoder estimate of wheel 0 (left) or 1 (right), stamped at reception."""
        with self._lock:
            self._fresh[wheel] = (stamp, pos_rev, vel_rev_s)
            left, right = self._fresh
            if left is None or right is None:
                return
            if self._used[0] is None or self._used[1] is None:
                self._used = [left[1], right[1]]          # the first pair sets the origin
            else:
                self._step(left[1] - self._used[0], right[1] - self._used[1])
                self._used = [left[1], right[1]]
            self._linear, self._angular = self.geometry.twist(left[2], right[2])
            self._stamp = max(left[0], right[0])
            self._fresh = [None, None]

    def _step(self, d_left_rev: float, d_right_rev: float) -> None:
        g = self.geometry
        circ = 2.0 * math.pi * g.radius
        dl, dr = g.left_sign * d_left_rev * circ, g.right_sign * d_right_rev * circ
        ds, dth = (dl + dr) / 2.0, (dr - dl) / g.separation
        mid = self._theta + dth / 2.0            # midpoint rule: exact for arcs to second order
        self._x += ds * math.cos(mid)
        self._y += ds * math.sin(mid)
        self._theta = wrap_angle(self._theta + dth)

    def read(self) -> Odometry:
        with self._lock:
            return Odometry(Pose2D(self._x, self._y, self._theta), self._linear, self._angular,
                            self._stamp)
