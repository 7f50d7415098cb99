"""Wheel slip seen by the scan: a robot whose wheels turn while it stands still keeps its pose."""

import math

import numpy as np
import pytest

from fetchd.drivers.types import Pose2D
from fetchd.localisation.localiser import Localiser
from fetchd.localisation.se2 import compose
from fetchd.localisation.stillness import overlap, stood_still
from fetchd.localisation.thinning import thin

from .synthetic import furnished_room, pose_error, room, scan

ROOM = furnished_room()
TEST = dict(distance=0.03, min_overlap=0.85, margin=0.3, min_points=20)


def view(segments, pose: Pose2D, seed: int) -> np.ndarray:
    return thin(scan(segments, pose, 70.0, 160, rng=np.random.default_rng(seed)), 0.05, 400)


def test_the_same_view_with_the_wheels_driven_or_turned_is_a_slip():
    here = Pose2D(1.0, 1.0, 0.3)
    before, after = view(ROOM, here, 1), view(ROOM, here, 2)
    for step in (Pose2D(0.25, 0.0, 0.0), Pose2D(0.0, 0.0, math.radians(15.0))):
        verdict = stood_still(before, after, step, **TEST)
        assert verdict.slipped and verdict.at_rest > 0.9 and verdict.at_odometry < verdict.at_rest - 0.3


def test_a_robot_that_moved_as_its_wheels_say_did_not_slip():
    here = Pose2D(1.0, 1.0, 0.3)
    for step in (Pose2D(0.25, 0.0, 0.0), Pose2D(0.0, 0.0, math.radians(15.0))):
        verdict = stood_still(view(ROOM, here, 1), view(ROOM, compose(here, step), 2), step, **TEST)
        assert not verdict.slipped and verdict.at_rest < 0.85


def test_along_a_corridor_a_view_that_looks_the_same_after_the_move_decides_nothing():
    corridor = room(-10.0, -0.6, 10.0, 0.6)            # the ends are out of range: two parallel walls
    here, step = Pose2D(0.0, 0.0, 0.0), Pose2D(0.3, 0.0, 0.0)
    before, after = view(corridor, here, 1), view(corridor, compose(here, step), 2)
    verdict = stood_still(before, after, step, **TEST)
    assert verdict.at_rest > 0.85 and not verdict.slipped        # both fit: no evidence either way


def test_off_or_too_few_points_is_never_a_slip():
    here = Pose2D(1.0, 1.0, 0.3)
    a = view(ROOM, here, 1)
    assert not stood_still(a, a, Pose2D(0.3, 0.0, 0.0), **{**TEST, "min_overlap": 0.0}).slipped
    assert not stood_still(a[:5], a[:5], Pose2D(0.3, 0.0, 0.0), **TEST).slipped
    assert overlap(np.zeros((0, 2)), a, Pose2D(), 0.03) == 0.0


def test_a_wedged_robot_keeps_its_pose_while_odometry_runs_on_and_each_keyframe_says_slipped():
    here = Pose2D(1.0, 1.0, 0.3)
    loc = Localiser({}, here)
    loc.update(here, scan(ROOM, here, rng=np.random.default_rng(0)), 0.0)
    odom = here
    for k in range(1, 9):                       # the wheels spin it 16 degrees a keyframe, it stays put
        odom = compose(odom, Pose2D(0.02, 0.0, math.radians(16.0)))
        u = loc.update(odom, scan(ROOM, here, rng=np.random.default_rng(k)), k * 0.5)
        assert u.keyframe is not None and u.slipped
    dxy, dth = pose_error(u.pose, here)
    assert dxy < 0.03 and dth < math.radians(1.5)
    assert loc.stats()["slips"] == 8
    # then it frees itself and drives on: not a slip, and the step is taken from where it stood
    truth = compose(here, Pose2D(0.3, 0.0, 0.0))
    u = loc.update(compose(odom, Pose2D(0.3, 0.0, 0.0)), scan(ROOM, truth, rng=np.random.default_rng(20)), 5.0)
    assert not u.slipped and u.match is not None
    assert pose_error(u.pose, truth)[0] < 0.05


def test_with_the_slip_test_off_the_wheels_carry_the_pose_away():
    here = Pose2D(1.0, 1.0, 0.3)
    loc = Localiser({"localisation": {"slip_overlap": 0.0}}, here)
    loc.update(here, scan(ROOM, here, rng=np.random.default_rng(0)), 0.0)
    odom = here
    for k in range(1, 9):
        odom = compose(odom, Pose2D(0.02, 0.0, math.radians(16.0)))
        u = loc.update(odom, scan(ROOM, here, rng=np.random.default_rng(k)), k * 0.5)
        assert not u.slipped
    assert pose_error(u.pose, here)[1] > math.radians(30.0) and loc.stats()["slips"] == 0


def _turn_in_place(loc, here, wheel_deg, true_deg, keyframes=8):
    """Keyframes of a turn in place where the wheels read ``wheel_deg`` a keyframe and the body
    turns ``true_deg``; returns the last update and the true pose."""
    odom, truth = here, here
    for k in range(1, keyframes + 1):
        odom = compose(odom, Pose2D(0.0, 0.0, math.radians(wheel_deg)))
        truth = compose(truth, Pose2D(0.0, 0.0, math.radians(true_deg)))
        u = loc.update(odom, scan(ROOM, truth, rng=np.random.default_rng(k)), k * 0.5)
        assert u.keyframe is not None
    return u, truth


@pytest.mark.parametrize("here", [Pose2D(1.0, 1.0, 0.3), Pose2D(3.5, 1.0, 2.5), Pose2D(3.0, 3.2, 1.0)])
def test_a_turn_the_wheels_over_read_is_followed_by_the_scan(here):
    """A base pressed against a table turns less than its wheels (random world 12: 20 deg/s against
    46 deg/s); the gate used to refuse every such keyframe and the map broke (27-36 deg off here)."""
    loc = Localiser({}, here)
    loc.update(here, scan(ROOM, here, rng=np.random.default_rng(0)), 0.0)
    u, truth = _turn_in_place(loc, here, 16.0, 7.0)
    assert pose_error(u.pose, truth)[1] < math.radians(2.0), (u.pose, truth)
    assert loc.stats()["turn_slips"] >= 6


def test_a_turn_more_than_the_wheels_is_not_taken_for_a_slip():
    """Only a shortfall is a slip's signature; a scan that says the body turned further than the
    wheels (a push, or a wrong match) stays refused by the gate."""
    here = Pose2D(1.0, 1.0, 0.3)
    loc = Localiser({}, here)
    loc.update(here, scan(ROOM, here, rng=np.random.default_rng(0)), 0.0)
    _turn_in_place(loc, here, 16.0, 25.0, keyframes=1)
    assert loc.stats()["turn_slips"] == 0


def test_a_turn_as_the_wheels_say_is_no_slip():
    here = Pose2D(1.0, 1.0, 0.3)
    loc = Localiser({}, here)
    loc.update(here, scan(ROOM, here, rng=np.random.default_rng(0)), 0.0)
    u, truth = _turn_in_place(loc, here, 16.0, 16.0)
    assert loc.stats()["turn_slips"] == 0 and pose_error(u.pose, truth)[1] < math.radians(1.5)
