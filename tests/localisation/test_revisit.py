"""A revisit matches the map already drawn: the near-keyframe submap, with loop closures off.

The square of test_loop_closure, driven twice with mildly drifting odometry
(1 % scale, 0.5°/m) and no loop closure allowed (``loop_radius = 0``): matching
against the last keyframes only is scan-to-scan odometry, whose errors add up
lap after lap; adding the older keyframes near the predicted pose
(``submap_near_keyframes``) ties the second lap to the first one's map. (With
drift past the match gate by the time of the revisit, the older keyframes are
refused instead and the loop closure has to fix it: test_loop_closure.)
"""

import pytest

from fetchd.localisation.localiser import Localiser

from .synthetic import ate, drifted_odometry, drive, furnished_room, square_path


def _online_ate(**settings):
    truth = square_path(side=4.0, laps=2)
    odom = drifted_odometry(truth, scale=0.01, drift_deg_per_m=0.5)
    loc = Localiser({"localisation": {"loop_radius": 0.0, **settings}}, odom[0])
    _, online = drive(loc, truth, odom, furnished_room(), fov_deg=70.0, rays=160, seed=7)
    last = 3 * len(truth) // 4        # the second lap's second half: the furthest driven
    return ate(online[last:], truth[last:])[0], ate(odom[last:], truth[last:])[0], loc


@pytest.fixture(scope="module")
def runs():
    return _online_ate(), _online_ate(submap_near_keyframes=0)


def test_the_second_lap_stays_on_the_first_laps_map(runs):
    (near, odom, loc), _ = runs
    assert loc.stats()["loop_closures"] == 0
    assert near < 0.10 and near < 0.2 * odom, (near, odom)


def test_recent_keyframes_alone_drift_more(runs):
    """Measured 0.077 against 0.147 m (the odometry calibration makes both better than they were:
    scan-to-scan matching alone gains most from it)."""
    (near, _, _), (recent, _, _) = runs
    assert near < 0.6 * recent, (near, recent)


def test_the_submap_is_the_recent_keyframes_plus_at_most_the_configured_older_ones(runs):
    (_, _, loc), _ = runs
    from fetchd.drivers.types import Pose2D
    s = loc.settings
    sub = loc._submap(Pose2D(0.0, 0.0, 0.0))
    recent, older = sub[-s.submap_keyframes:], sub[:-s.submap_keyframes]
    assert [k.id for k in recent] == [k.id for k in loc.keyframes[-s.submap_keyframes:]]
    assert 0 < len(older) <= s.submap_near_keyframes
    assert all(abs(k.pose.x) <= s.submap_radius + 0.5 and abs(k.pose.y) <= s.submap_radius + 0.5 for k in older)
