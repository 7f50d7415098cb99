"""Driving the simulated base: odometry from the wheels agrees with ground truth.

Tolerances (stated, and what the mission's navigation is designed around):
a 1 m straight drive's odometry is within 2 cm and 1° of the true motion and
the true distance is within 3 cm of the commanded metre; a 90° turn in place
reads within 2° of the true turn, and the true turn is within 3° of 90°.
"""

from __future__ import annotations

import math

import pytest

from fetchd.sim_driver.truth import GroundTruth, relative_pose

from fetchd.sim_driver.base import SimBase

from .helpers import drive, lab, make_sim, wrap


@pytest.fixture
def rig():
    sim = make_sim(lab())
    base = SimBase(sim, sim.clock)
    base.open()
    yield sim, sim.clock, base, GroundTruth(sim)
    base.close()
    sim.close()


def test_drive_one_metre_straight_matches_ground_truth(rig):
    _, clock, base, truth = rig
    start_truth, start_odo = truth.robot_pose(), base.odometry().pose
    drive(clock, base, 0.25, 0.0, 4.0)
    moved = relative_pose(start_truth, truth.robot_pose())
    odo = base.odometry().pose
    odo_moved = relative_pose((start_odo.x, start_odo.y, start_odo.theta), (odo.x, odo.y, odo.theta))
    assert math.hypot(moved[0], moved[1]) == pytest.approx(1.0, abs=0.03)
    assert abs(moved[1]) < 0.02
    assert math.hypot(odo_moved[0] - moved[0], odo_moved[1] - moved[1]) < 0.02
    assert abs(wrap(odo_moved[2] - moved[2])) < math.radians(1.0)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_turn_ninety_degrees_matches_ground_truth(rig, direction):
    _, clock, base, truth = rig
    start_truth, start_odo = truth.robot_pose(), base.odometry().pose
    drive(clock, base, 0.0, direction * 0.5, math.pi)
    turned = wrap(truth.robot_pose()[2] - start_truth[2])
    odo_turned = wrap(base.odometry().pose.theta - start_odo.theta)
    assert turned == pytest.approx(direction * math.pi / 2, abs=math.radians(3.0))
    assert abs(wrap(odo_turned - turned)) < math.radians(2.0)
    moved = relative_pose(start_truth, truth.robot_pose())
    assert math.hypot(moved[0], moved[1]) < 0.02


def test_base_stops_at_its_deadline_without_a_new_command(rig):
    _, clock, base, truth = rig
    start = truth.robot_pose()
    base.set_velocity(0.3, 0.0, clock.now() + 0.5)
    clock.sleep_until(clock.now() + 2.0)
    stopped = truth.robot_pose()
    clock.sleep_until(clock.now() + 1.0)
    assert relative_pose(start, stopped)[0] < 0.3 * 0.5 + 0.02
    assert math.dist(stopped[:2], truth.robot_pose()[:2]) < 1e-3


def test_odometry_is_not_ground_truth():
    """Odometry starts at zero in its own frame, wherever the robot stands in the world."""
    sim = make_sim(lab())
    try:
        base = SimBase(sim, sim.clock)
        base.open()
        x, y, _ = GroundTruth(sim).robot_pose()
        assert (x, y) == pytest.approx((3.0, 3.0), abs=0.01)
        pose = base.odometry().pose
        assert (pose.x, pose.y, pose.theta) == (0.0, 0.0, 0.0)
    finally:
        sim.close()
