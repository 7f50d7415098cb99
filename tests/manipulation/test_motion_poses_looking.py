"""Arm moves (arrive, blocked, timeout, a gripper held open by an object), named poses, head aiming."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from fetchd.description import DEFAULT, camera_in_base
from fetchd.drivers.types import GripperState, JointState
from fetchd.manipulation.looking import gripper_box, look_tilt, world_to_base
from fetchd.manipulation.motion import ArmMove, MoveRunner, Progress
from fetchd.manipulation.poses import POSE_NAMES, PoseError, named_pose, pose_height
from fetchd.manipulation.verify import Vote, moved_signal
from fetchd.drivers.types import Pose2D
from fetchd.perception.geometry import invert_transform, transform_points
from fetchd.testing.grasp_scenes import CAMERA

CFG = SimpleNamespace(joint_tolerance=0.03, aperture_tolerance=0.003, settle_time=0.4, move_timeout=3.0,
                      command_duration=0.2)
NAMES = ("a", "b")


def js(*q):
    return JointState(NAMES, tuple(q))


def test_a_move_passes_its_waypoints_and_arrives():
    runner = MoveRunner(None, CFG)
    move = ArmMove("m", ({"a": 0.1, "b": 0.0}, {"a": 0.2, "b": 0.0}))
    assert runner.update(move, 0.0, js(0.0, 0.0), GripperState(0.05)) is Progress.MOVING
    assert runner.update(move, 0.1, js(0.09, 0.0), GripperState(0.05)) is Progress.MOVING
    assert move.index == 1                           # within 3 tolerances of the first: passed
    assert runner.update(move, 0.2, js(0.19, 0.0), GripperState(0.05)) is Progress.DONE


def test_an_arm_that_stops_short_is_blocked_and_one_that_crawls_times_out():
    runner = MoveRunner(None, CFG)
    move = ArmMove("m", ({"a": 1.0, "b": 0.0},))
    t, progress = 0.0, Progress.MOVING
    while progress is Progress.MOVING and t < 2.0:
        progress = runner.update(move, t, js(0.5, 0.0), GripperState(0.05))
        t += 0.1
    assert progress is Progress.BLOCKED and t < 1.0
    crawl = ArmMove("m", ({"a": 1.0, "b": 0.0},))
    t, q, progress = 0.0, 0.0, Progress.MOVING
    while progress is Progress.MOVING:
        progress = runner.update(crawl, t, js(q, 0.0), GripperState(0.05))
        t, q = t + 0.1, q + 0.01                     # moving, but never arriving in time
    assert progress is Progress.TIMEOUT and t == pytest.approx(3.1, abs=0.15)


def test_a_gripper_closing_on_an_object_arrives_when_it_stops_only_if_told_so():
    runner = MoveRunner(None, CFG)
    grip = ArmMove("close", (), aperture=0.03, settle_gripper=True)
    stuck = ArmMove("open", (), aperture=0.074)
    results = {}
    for move in (grip, stuck):
        t, progress = 0.0, Progress.MOVING
        while progress is Progress.MOVING and t < 2.0:
            progress = runner.update(move, t, js(0, 0), GripperState(0.041))   # the object holds it at 41 mm
            t += 0.1
        results[move.name] = progress
    assert results == {"close": Progress.DONE, "open": Progress.BLOCKED}


def test_named_poses_mean_what_they_say():
    for name in POSE_NAMES:
        q = named_pose(DEFAULT, name)
        assert all(DEFAULT.arm.limits[n].contains(v) for n, v in q.items())
    x, y, z = pose_height(DEFAULT, named_pose(DEFAULT, "carry", 0.3))
    assert z == pytest.approx(0.3, abs=1e-6)
    assert math.hypot(x, y) <= DEFAULT.base.footprint_radius          # the held object stays over the base
    assert abs(y) > 0.1                                               # beside the body, not in front of the camera
    hx, _, hz = pose_height(DEFAULT, named_pose(DEFAULT, "handover"))
    assert hx > 0.2 and hz > 0.6                                      # out and up, towards a person
    with pytest.raises(PoseError, match="must be one of"):
        named_pose(DEFAULT, "wave")


@pytest.mark.parametrize("point", [(0.35, 0.0, 0.02), (0.6, 0.1, 0.3), (1.5, -0.2, 0.0), (0.3, 0.0, 0.45)])
def test_look_tilt_puts_the_point_on_the_middle_row(point):
    tilt = look_tilt(DEFAULT, point)
    opt = transform_points(invert_transform(camera_in_base(DEFAULT.head, 0.0, tilt)), np.asarray(point))
    row = opt[1] / opt[2] * CAMERA.fy + CAMERA.cy
    assert row == pytest.approx(CAMERA.cy, abs=1.0)


def test_world_to_base_and_the_gripper_box():
    assert world_to_base(Pose2D(1.0, 2.0, math.pi / 2), (1.0, 3.0, 0.2)) == pytest.approx((1.0, 0.0, 0.2))
    carry = named_pose(DEFAULT, "carry")
    x, y, z = pose_height(DEFAULT, carry)
    cam = camera_in_base(DEFAULT.head, math.atan2(y, x + 0.1), look_tilt(DEFAULT, (x, y, z - 0.04),
                                                                       math.atan2(y, x + 0.1)))
    box = gripper_box(DEFAULT, carry, cam, CAMERA, 0.05)
    assert box is not None
    x1, y1, x2, y2 = box
    assert 0 <= x1 < x2 < CAMERA.width and 0 <= y1 < y2 < CAMERA.height
    behind = camera_in_base(DEFAULT.head, math.pi / 2, 0.0) @ np.diag([1, 1, -1, 1])   # looking away
    assert gripper_box(DEFAULT, carry, behind, CAMERA, 0.05) is None


def test_moved_counts_pixels_too_near_to_measure_as_hidden_not_vacated():
    before = np.full((40, 40), 1.0, np.float32)
    before[10:30, 10:30] = 0.9                       # the object stands 10 cm nearer than the floor
    after = before.copy()
    after[10:30, 10:30] = np.nan                     # the arm right in front of the camera: no depth
    s = moved_signal(before, after, (5, 5, 35, 35))
    assert s.vote is Vote.UNKNOWN and "hidden" in s.detail
    after[10:30, 10:30] = 1.0                        # gone: the floor behind it is seen
    assert moved_signal(before, after, (5, 5, 35, 35)).vote is Vote.HELD


def test_a_move_s_setpoint_travels_at_the_joint_speed_limit_the_farthest_joint_setting_the_pace():
    """A servo sent straight to a quarter-turn target swings at its top speed (the simulator's drop
    swung the waist 75° in 0.4 s and skidded the base 18° round); the setpoint ramps instead."""
    from fetchd.manipulation.motion import ArmMove
    move = ArmMove("place_above", ({"waist": 0.0, "shoulder": 0.5},))
    at = {"waist": 1.5, "shoulder": 0.2}
    assert move.setpoint(10.0, at, 1.0) == {"waist": 1.5, "shoulder": 0.2}, "starts where the arm stands"
    half = move.setpoint(10.75, {"waist": 0.9, "shoulder": 0.4}, 1.0)
    assert half["waist"] == pytest.approx(0.75) and half["shoulder"] == pytest.approx(0.35), \
        "1.5 rad to go at 1 rad/s: half way at 0.75 s, the shoulder in proportion"
    assert move.setpoint(12.0, at, 1.0) == {"waist": 0.0, "shoulder": 0.5}, "there, and held there"
    assert ArmMove("x", ({"waist": 0.0},)).setpoint(0.0, at, 0.0) == {"waist": 0.0}, "0: no limit"
    two = ArmMove("x", ({"waist": 0.0}, {"waist": -0.5}))
    two.setpoint(0.0, {"waist": 0.2}, 1.0)
    two.index = 1                                 # the next waypoint ramps from where the arm is then
    assert two.setpoint(1.0, {"waist": 0.02}, 1.0) == {"waist": pytest.approx(0.02)}
    assert two.setpoint(1.26, {"waist": 0.02}, 1.0)["waist"] == pytest.approx(-0.24)
