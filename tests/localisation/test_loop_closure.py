"""Loop closure straightens a drifted square: the issue's acceptance test for localisation.

The robot spins once in place, then drives a 4 x 4 m square twice in a furnished
6 x 6 m room, with the simulator's odometry faults (3 % scale, 2°/m heading
drift) and a 70° camera reaching 4 m. Scans are rendered from the TRUE pose; the
localiser only sees them and the drifted odometry. One drive, several checks.
"""

import math

import numpy as np
import pytest

from fetchd.localisation.localiser import Localiser
from fetchd.localisation.se2 import between, compose

from .synthetic import ate, drifted_odometry, drive, furnished_room, pose_error, square_path


@pytest.fixture(scope="module")
def run():
    """truth, odometry, the localiser after the drive, its updates and the online poses."""
    truth = square_path(side=4.0, laps=2)
    odom = drifted_odometry(truth, scale=0.03, drift_deg_per_m=2.0)
    loc = Localiser({}, odom[0])
    updates, online = drive(loc, truth, odom, furnished_room(), fov_deg=70.0, rays=160, seed=7)
    return truth, odom, loc, updates, online


def keyframe_truth(loc, truth):
    return [truth[int(round(kf.stamp * 5.0))] for kf in loc.keyframes]


def test_odometry_alone_is_far_off(run):
    truth, odom, *_ = run
    assert ate(odom, truth)[0] > 0.3
    assert pose_error(odom[-1], truth[-1])[0] > 0.3


def test_the_corrected_pose_ends_where_the_robot_is(run):
    truth, odom, loc, updates, online = run
    dist, dth = pose_error(online[-1], truth[-1])
    assert dist < 0.10 and math.degrees(dth) < 2.0, (dist, math.degrees(dth))
    assert dist < 0.1 * pose_error(odom[-1], truth[-1])[0]


def test_the_optimised_trajectory_is_straight(run):
    """ATE of the keyframes at their corrected poses (after every loop closure)."""
    truth, odom, loc, *_ = run
    rmse, worst = ate([k.pose for k in loc.keyframes], keyframe_truth(loc, truth))
    assert rmse < 0.10 and worst < 0.25, (rmse, worst)
    assert rmse < 0.1 * ate(odom, truth)[0]


def test_the_pose_as_it_was_reported_stays_near_the_truth(run):
    """The online pose (what the navigator used at each frame, before later loop closures)."""
    truth, odom, _, _, online = run
    rmse, worst = ate(online, truth)
    assert rmse < 0.25 and rmse < 0.15 * ate(odom, truth)[0], (rmse, worst)


def test_loops_closed_and_bumped_the_generation(run):
    _, _, loc, updates, _ = run
    closed = [u for u in updates if u.loop_closed]
    st = loc.stats()
    assert len(closed) >= 1 and st["loop_closures"] == len(closed) == loc.generation
    assert st["loop_attempts"] >= st["loop_closures"]
    # none in the first lap's first sides: nothing old is near yet
    assert all(u.keyframe.id > loc.settings.loop_min_separation for u in closed)


def test_keyframes_follow_the_spacing_rule(run):
    truth, odom, loc, updates, _ = run
    kfs = loc.keyframes
    assert [k.id for k in kfs] == list(range(len(kfs)))
    assert sum(u.keyframe is not None for u in updates) == len(kfs) == loc.stats()["keyframes"]
    for a, b in zip(kfs, kfs[1:]):
        step = between(a.odom, b.odom)
        assert (math.hypot(step.x, step.y) >= loc.settings.keyframe_distance - 1e-9
                or abs(step.theta) >= math.radians(loc.settings.keyframe_angle_deg) - 1e-9)
    assert all(0 < len(k.points) <= loc.settings.max_scan_points for k in kfs)


def test_every_update_applies_the_correction_of_its_time(run):
    """A non-keyframe update returns to_map(odom) with the correction from the last keyframe."""
    _, odom, loc, updates, _ = run
    last_kf = None
    for o, u in zip(odom, updates):
        if u.keyframe is not None:
            last_kf = u.keyframe
            continue
        expected = compose(last_kf.pose, between(last_kf.odom, o))
        assert pose_error(u.pose, expected)[0] < 1e-9
    final = loc.keyframes[-1]
    assert pose_error(loc.to_map(final.odom), final.pose)[0] < 1e-9


def test_stats_report_time_per_keyframe(run):
    st = run[2].stats()
    ms = st["ms_per_keyframe"]
    assert 0 < ms["p50"] <= ms["p95"] <= ms["max"] and ms["mean"] > 0
    assert st["matches_ok"] + st["matches_partial"] + st["matches_rejected"] + st["unmatched"] == st["keyframes"] - 1
    assert np.isfinite(list(ms.values())).all()
