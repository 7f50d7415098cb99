"""A ring of stamped odometry poses, looked up at a camera frame's capture stamp.

Frames reach perception tens to hundreds of milliseconds after capture; by then
a turning robot has moved on, and a detection placed with the *latest* pose is
smeared around the robot (0.2 s at 1 rad/s puts an object 2 m away 0.4 m off).
The buffer keeps the recent poses and interpolates the one at the frame's
stamp: linearly in x, y and along the shortest arc in heading.

A stamp outside the buffer is an error, never a silent clamp: older than the
oldest pose (the buffer is too short, or the frame is stale), or newer than the
newest by more than ``future_tolerance`` (odometry has stopped arriving). Just
past the newest pose, within the tolerance, the pose is extrapolated with the
newest sample's velocities, because the camera and the base tick on separate
clocks and a frame may legitimately be stamped a few milliseconds after the
last odometry reading. A gap between samples longer than ``max_gap`` is an
error too: interpolating across a stalled odometry stream would hide the stall.

The buffer holds odometry; :meth:`PoseBuffer.pose_at` answers on the *map*:
the odometry pose corrected by the map frame it was given (the localisation's
map <- odom correction, :class:`~fetchd.control.map_frame.MapFrame`), so
detections land where the corrected map has them. :meth:`PoseBuffer.odom_at`
is the raw odometry, which localisation itself needs.

Thread-safe: the control loop adds poses while perception workers look them up.
"""

from __future__ import annotations

import bisect
import math
import threading
from typing import Iterable

from ..drivers.types import Odometry, Pose2D, wrap_angle
from ..errors import FetchdError

__all__ = ["PoseBuffer", "PoseLookupError", "PoseTooOld", "PoseInFuture", "PoseGap",
           "PoseBufferEmpty", "interpolate_pose", "wrap_angle"]


class PoseLookupError(FetchdError):
    """No trustworthy pose at the requested stamp (the message says why and the buffer's span)."""


class PoseBufferEmpty(PoseLookupError):
    """No odometry has been recorded yet."""


class PoseTooOld(PoseLookupError):
    """The stamp precedes the oldest pose kept."""


class PoseInFuture(PoseLookupError):
    """The stamp is later than the newest pose by more than the tolerance."""


class PoseGap(PoseLookupError):
    """The stamp falls between two poses further apart than ``max_gap``."""


def interpolate_pose(a: Odometry, b: Odometry, stamp: float) -> Pose2D:
    """The pose at ``stamp`` between samples ``a`` and ``b`` (linear x, y; shortest-arc theta)."""
    span = b.stamp - a.stamp
    f = 0.0 if span <= 0.0 else (stamp - a.stamp) / span
    dtheta = wrap_angle(b.pose.theta - a.pose.theta)
    return Pose2D(a.pose.x + f * (b.pose.x - a.pose.x),
                  a.pose.y + f * (b.pose.y - a.pose.y),
                  wrap_angle(a.pose.theta + f * dtheta))


def _extrapolate(o: Odometry, dt: float) -> Pose2D:
    """Unicycle motion from ``o`` for ``dt`` seconds at its body velocities (exact arc)."""
    th, v, w = o.pose.theta, o.linear, o.angular
    if abs(w) < 1e-9:
        return Pose2D(o.pose.x + v * dt * math.cos(th), o.pose.y + v * dt * math.sin(th), th)
    th2 = th + w * dt
    r = v / w
    return Pose2D(o.pose.x + r * (math.sin(th2) - math.sin(th)),
                  o.pose.y - r * (math.cos(th2) - math.cos(th)), wrap_angle(th2))


class PoseBuffer:
    """The last ``capacity`` odometry samples, in stamp order, with interpolated lookup.

    At the control rate of 50 Hz the default 500 samples cover 10 s, far more
    than any camera lag; ``max_gap`` (s) bounds the spacing interpolated
    across, ``future_tolerance`` (s) how far past the newest sample a lookup
    may extrapolate.
    """

    def __init__(self, capacity: int = 500, *, future_tolerance: float = 0.05,
                 max_gap: float = 0.5, frame=None) -> None:
        if capacity < 2:
            raise ValueError("capacity must be at least 2 samples")
        if future_tolerance < 0 or max_gap <= 0:
            raise ValueError("future_tolerance must be >= 0 and max_gap > 0 seconds")
        self.capacity = int(capacity)
        self.future_tolerance = float(future_tolerance)
        self.max_gap = float(max_gap)
        #: the map frame poses are answered in (anything with ``to_map(Pose2D)``); None: odometry
        self.frame = frame
        # plain lists: bisect needs O(1) indexing, and dropping the oldest of a few
        # hundred samples costs less than the lookups it keeps fast
        self._samples: list[Odometry] = []
        self._stamps: list[float] = []
        self._lock = threading.Lock()

    def add(self, odom: Odometry) -> None:
        """Record one sample. Normally stamps increase; a late sample is inserted in order,
        one with an existing stamp replaces it, one older than everything kept is dropped."""
        if not math.isfinite(odom.stamp):
            raise ValueError(f"odometry stamp must be finite, got {odom.stamp!r}")
        with self._lock:
            i = bisect.bisect_left(self._stamps, odom.stamp)
            if i < len(self._stamps) and self._stamps[i] == odom.stamp:
                self._samples[i] = odom
                return
            if i == 0 and len(self._stamps) >= self.capacity:
                return
            self._samples.insert(i, odom)
            self._stamps.insert(i, odom.stamp)
            if len(self._stamps) > self.capacity:
                del self._samples[0]
                del self._stamps[0]

    def extend(self, samples: Iterable[Odometry]) -> None:
        for s in samples:
            self.add(s)

    def __len__(self) -> int:
        with self._lock:
            return len(self._samples)

    def span(self) -> tuple[float, float] | None:
        """(oldest, newest) stamps kept, or None when empty."""
        with self._lock:
            return (self._stamps[0], self._stamps[-1]) if self._stamps else None

    def latest(self) -> Odometry:
        with self._lock:
            if not self._samples:
                raise PoseBufferEmpty("no odometry recorded yet")
            return self._samples[-1]

    def clear(self) -> None:
        """Forget everything (e.g. after the odometry was reset to a new origin)."""
        with self._lock:
            self._samples.clear()
            self._stamps.clear()

    def pose_at(self, stamp: float) -> Pose2D:
        """The base's pose on the map at ``stamp``; raises a :class:`PoseLookupError` subclass if unknown."""
        odom = self.odom_at(stamp)
        return odom if self.frame is None else self.frame.to_map(odom)

    def odom_at(self, stamp: float) -> Pose2D:
        """The base's odometry pose at ``stamp``; raises a :class:`PoseLookupError` subclass if unknown."""
        if not math.isfinite(stamp):
            raise PoseLookupError(f"cannot look up a pose at non-finite stamp {stamp!r}")
        with self._lock:
            if not self._samples:
                raise PoseBufferEmpty(f"no odometry recorded yet (pose wanted at t={stamp:.3f})")
            first, last = self._stamps[0], self._stamps[-1]
            if stamp > last:
                dt = stamp - last
                if dt > self.future_tolerance:
                    raise PoseInFuture(
                        f"pose wanted at t={stamp:.3f} is {dt * 1000:.0f} ms after the newest "
                        f"odometry (t={last:.3f}); tolerance {self.future_tolerance * 1000:.0f} ms "
                        "— is odometry still arriving?")
                return _extrapolate(self._samples[-1], dt)
            if stamp < first:
                raise PoseTooOld(
                    f"pose wanted at t={stamp:.3f} is {(first - stamp) * 1000:.0f} ms before the "
                    f"oldest odometry kept (t={first:.3f}, buffer spans {last - first:.2f} s); "
                    "the frame is stale or the buffer too short")
            i = bisect.bisect_left(self._stamps, stamp)
            b = self._samples[i]
            if self._stamps[i] == stamp:
                return b.pose
            a = self._samples[i - 1]
        if b.stamp - a.stamp > self.max_gap:
            raise PoseGap(f"pose wanted at t={stamp:.3f} falls in a {b.stamp - a.stamp:.2f} s gap "
                          f"in odometry (t={a.stamp:.3f} … {b.stamp:.3f}; max_gap {self.max_gap} s)")
        return interpolate_pose(a, b, stamp)
