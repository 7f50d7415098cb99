"""A search that starts next to where its target is believed to lie looks round with the head down
first: an object dropped from the hand lies closer than the search tilt's view of the floor begins."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from fetchd.drivers.types import Pose2D
from fetchd.errors import FetchdError
from fetchd.navigation.target_kinds import LOW_NEAR_TILT, LOW_TILT
from fetchd.testing.synthetic import Scene

from nav_helpers import frame, stub_navigator


def _turning(tmp_path):
    nav, robot, seen = stub_navigator(tmp_path, grid_size=120)
    nav.poses = SimpleNamespace(odom_at=lambda stamp: robot.odometry.pose)
    return nav, robot


def _scan_reasons(nav, robot, cycles):
    """Cycle with the base turned 0.3 rad a cycle, as the scan commands; (tilt, reason) each cycle."""
    out = []
    for _ in range(cycles):
        nav.cycle(frame(Scene([]), robot.pose))
        out.append((robot.heads[-1], nav.last_command.reason))
        p = robot.odometry.pose
        robot.odometry.pose = Pose2D(p.x, p.y, p.theta + 0.3)
    return out


def test_a_search_next_to_the_drop_scans_head_down_then_farther(tmp_path):
    nav, robot = _turning(tmp_path)
    nav.approach("banana", "mapped", near=(0.4, -0.2))
    seen = _scan_reasons(nav, robot, 50)
    near = [i for i, (tilt, why) in enumerate(seen) if "near scan" in why]
    far = [i for i, (tilt, why) in enumerate(seen) if why.startswith("360-degree scan")]
    assert near and far and max(near) < min(far), seen
    assert all(seen[i][0] == LOW_NEAR_TILT for i in near), "the near scan looks down at the floor close by"
    assert all(seen[i][0] == LOW_TILT for i in far), "then the ordinary scan looks farther"
    assert 0.3 * len(near) >= 2 * math.pi - 0.3, "a whole turn with the head down"


def test_a_search_far_from_the_last_sighting_scans_as_ever(tmp_path):
    nav, robot = _turning(tmp_path)
    nav.approach("banana", "mapped", near=(3.0, 0.0))
    seen = _scan_reasons(nav, robot, 5)
    assert all(tilt == LOW_TILT and why.startswith("360-degree scan") for tilt, why in seen), seen


@pytest.mark.parametrize("near, words", [((math.nan, 0.0), "finite"), (("x", 1.0), "map point"),
                                         ((1.0,), "map point"), (5, "map point")])
def test_a_bad_near_point_is_refused_before_anything_moves(tmp_path, near, words):
    nav, robot = _turning(tmp_path)
    with pytest.raises(FetchdError, match=words):
        nav.approach("banana", "mapped", near=near)
    assert nav.status().get("job") in (None, {}) or not robot.drives
