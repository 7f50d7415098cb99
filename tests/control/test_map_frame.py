"""The map frame and the SE(2) algebra it rests on."""

from __future__ import annotations

import math

import pytest

from fetchd.control.map_frame import MapFrame
from fetchd.drivers.types import Pose2D, Odometry
from fetchd.perception.pose_buffer import PoseBuffer


def close(a: Pose2D, b: Pose2D, tol=1e-9) -> bool:
    return abs(a.x - b.x) < tol and abs(a.y - b.y) < tol and abs(math.remainder(a.theta - b.theta, math.tau)) < tol


def test_compose_inverse_and_relative():
    a, b = Pose2D(1.0, 2.0, 0.5), Pose2D(-0.3, 0.7, -2.0)
    assert close(a.compose(a.inverse()), Pose2D())
    assert close(a.compose(b).relative_to(a), b)
    assert close(Pose2D(1, 0, math.pi / 2).compose(Pose2D(1, 0, 0)), Pose2D(1, 1, math.pi / 2))


def test_map_frame_corrects_and_pose_buffer_answers_on_the_map():
    frame = MapFrame()
    buf = PoseBuffer(frame=frame)
    buf.add(Odometry(Pose2D(1.0, 0.0, 0.0), 0.0, 0.0, 10.0))
    buf.add(Odometry(Pose2D(2.0, 0.0, 0.0), 0.0, 0.0, 10.4))
    assert close(buf.pose_at(10.2), Pose2D(1.5, 0.0, 0.0))
    frame.set(Pose2D(0.0, 1.0, math.pi / 2))     # the map says: turned a quarter and shifted
    assert close(buf.odom_at(10.2), Pose2D(1.5, 0.0, 0.0))
    assert close(buf.pose_at(10.2), Pose2D(0.0, 2.5, math.pi / 2))
    assert close(frame.to_odom(frame.to_map(Pose2D(0.3, -0.2, 1.0))), Pose2D(0.3, -0.2, 1.0))
