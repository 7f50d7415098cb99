"""Pose buffer: interpolation (linear x, y; shortest-arc theta), extrapolation, clear errors."""

from __future__ import annotations

import math
import threading

import pytest

from fetchd.drivers.types import Odometry, Pose2D
from fetchd.perception.pose_buffer import (PoseBuffer, PoseBufferEmpty, PoseGap, PoseInFuture,
                                           PoseTooOld, interpolate_pose, wrap_angle)


def _odom(t, x=0.0, y=0.0, th=0.0, v=0.0, w=0.0) -> Odometry:
    return Odometry(Pose2D(x, y, th), v, w, t)


def test_linear_interpolation_and_exact_hits():
    buf = PoseBuffer(max_gap=1.0)
    buf.add(_odom(1.0, 0.0, 0.0, 0.0))
    buf.add(_odom(2.0, 1.0, -2.0, 1.0))
    p = buf.pose_at(1.25)
    assert (p.x, p.y, p.theta) == pytest.approx((0.25, -0.5, 0.25))
    assert buf.pose_at(2.0) == Pose2D(1.0, -2.0, 1.0)
    assert buf.pose_at(1.0) == Pose2D(0.0, 0.0, 0.0)


def test_heading_takes_the_shortest_arc_across_pi():
    a = _odom(0.0, th=math.radians(170))
    b = _odom(1.0, th=math.radians(-170))
    mid = interpolate_pose(a, b, 0.5)
    assert abs(wrap_angle(mid.theta - math.pi)) < 1e-12        # through 180°, not through 0°
    quarter = interpolate_pose(a, b, 0.25)
    assert math.degrees(quarter.theta) == pytest.approx(175.0)


def test_too_old_and_in_future_are_errors_naming_the_span():
    buf = PoseBuffer(future_tolerance=0.05)
    with pytest.raises(PoseBufferEmpty, match="no odometry"):
        buf.pose_at(0.0)
    buf.extend(_odom(t) for t in (10.0, 10.1, 10.2))
    with pytest.raises(PoseTooOld, match=r"before the oldest odometry kept \(t=10.000"):
        buf.pose_at(9.9)
    with pytest.raises(PoseInFuture, match=r"100 ms after the newest odometry"):
        buf.pose_at(10.3)


def test_within_tolerance_extrapolates_with_the_newest_velocities():
    buf = PoseBuffer(future_tolerance=0.05)
    buf.add(_odom(0.0))
    buf.add(_odom(1.0, 1.0, 0.0, 0.0, v=0.5, w=0.0))
    p = buf.pose_at(1.04)
    assert (p.x, p.y, p.theta) == pytest.approx((1.02, 0.0, 0.0))
    buf.add(_odom(2.0, 0.0, 0.0, 0.0, v=0.0, w=1.0))            # turning on the spot
    assert buf.pose_at(2.05).theta == pytest.approx(0.05)


def test_gap_in_odometry_is_not_interpolated_across():
    buf = PoseBuffer(max_gap=0.5)
    buf.add(_odom(0.0))
    buf.add(_odom(2.0, x=1.0))
    with pytest.raises(PoseGap, match="2.00 s gap"):
        buf.pose_at(1.0)


def test_ring_keeps_the_newest_and_orders_late_samples():
    buf = PoseBuffer(capacity=3)
    buf.extend(_odom(t, x=t) for t in (0.0, 1.0, 2.0, 3.0))
    assert buf.span() == (1.0, 3.0)
    with pytest.raises(PoseTooOld):
        buf.pose_at(0.5)
    buf.add(_odom(2.5, x=100.0))                               # late, inserted in order
    assert buf.span() == (2.0, 3.0) and len(buf) == 3
    assert buf.pose_at(2.5).x == 100.0
    buf.add(_odom(0.1, x=-1.0))                                # older than all kept: dropped
    assert buf.span() == (2.0, 3.0)
    buf.add(_odom(3.0, x=7.0))                                 # same stamp: replaced
    assert buf.latest().pose.x == 7.0


def test_concurrent_writers_and_readers():
    buf = PoseBuffer(capacity=10000)
    buf.add(_odom(0.0))
    errors: list[BaseException] = []

    def write():
        for i in range(1, 2001):
            buf.add(_odom(i * 0.01, x=i * 0.01))

    def read():
        try:
            for _ in range(2000):
                lo, hi = buf.span()
                t = (lo + hi) / 2
                assert buf.pose_at(t).x == pytest.approx(t)
        except BaseException as exc:  # reported below, on the test thread
            errors.append(exc)

    threads = [threading.Thread(target=write), threading.Thread(target=read)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    assert len(buf) == 2001
