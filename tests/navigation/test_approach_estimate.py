"""A mapped approach to a target perception confirmed earlier that is not in view now.

A bin seen while the robot searched for the object, or one the robot already
stands at with its tag below the camera, must be approached from perception's
estimate: waiting for a sighting that never comes stood the robot still for a
whole return at a bin it had just reached (simulator, random seed 5).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

from fetchd.testing.synthetic import Scene

from nav_helpers import frame, stub_navigator


def _navigator_with_a_confirmed_tag(tmp_path, at):
    nav, robot, seen = stub_navigator(tmp_path, grid_size=160)
    tag = SimpleNamespace(position=(at[0], at[1], 0.15), n_observations=12, confidence=1.0, last_stamp=0.0)
    nav.perception = SimpleNamespace(add_listener=lambda fn: None,
                                     best=lambda name: tag if name == "tag:0" else None)
    nav.poses = SimpleNamespace(odom_at=lambda stamp: robot.odometry.pose)
    return nav, robot, seen


def _results(seen):
    return [e for e in seen if e["kind"] == "navigation" and "result" in e]


def test_a_confirmed_bin_within_the_standoff_but_out_of_view_is_reached(tmp_path):
    nav, robot, seen = _navigator_with_a_confirmed_tag(tmp_path, (0.3, 0.0))
    nav.approach("tag:0")
    fr = frame(Scene([]), robot.pose)                  # nothing in view: the tag is below the camera
    for _ in range(5):
        nav.cycle(fr)
        if _results(seen):
            break
    (ev,) = _results(seen)
    assert ev["result"] == "reached" and ev["target"]["class"] == "tag:0", ev


def test_a_confirmed_bin_across_the_room_is_planned_to_without_a_scan_for_it(tmp_path):
    nav, robot, seen = _navigator_with_a_confirmed_tag(tmp_path, (2.5, 0.0))
    nav.approach("tag:0")
    fr = frame(Scene([]), robot.pose)
    for _ in range(3):
        nav.cycle(fr)
    notes = [e.get("note", "") for e in seen if e["kind"] == "navigation"]
    assert not any("no sighting of the target yet" in n for n in notes), notes
    assert nav.path and abs(nav.path[-1][0] - 2.5) < 0.6, nav.path


def _planned_end(tmp_path, at, facing):
    nav, robot, seen = _navigator_with_a_confirmed_tag(tmp_path, at)
    nav.perception.facing = lambda name: facing if name == "tag:0" else None
    nav.approach("tag:0")
    fr = frame(Scene([]), robot.pose)
    for _ in range(3):
        nav.cycle(fr)
    assert nav.path, seen
    return nav.path[-1], nav.cfg.standoff


def test_a_bin_whose_tag_faces_sideways_is_approached_from_the_front_of_the_tag(tmp_path):
    """The tag at (1.5, 0) faces +y: the path ends a standoff out along its normal, where the tag
    stays in view for the drop, not on the near side the straight line arrives at."""
    (x, y), standoff = _planned_end(tmp_path, (1.5, 0.0), math.pi / 2)
    assert math.hypot(x - 1.5, y - standoff) <= 0.15 + 0.05, (x, y)


def test_without_a_facing_the_bin_is_approached_along_the_line_to_it(tmp_path):
    (x, y), standoff = _planned_end(tmp_path, (1.5, 0.0), None)
    assert abs(y) < 0.1 and abs(y - standoff) > 0.3, (x, y)


def test_an_estimate_withdrawn_mid_approach_sends_the_job_back_to_exploring(tmp_path):
    """Perception withdraws an estimate it saw empty (fetchd.perception.refutation): the approach
    drops its path to that spot and searches again rather than drive on to where nothing is."""
    nav, robot, seen = stub_navigator(tmp_path, grid_size=160)
    banana = SimpleNamespace(position=(2.5, 0.0, 0.02), n_observations=12, confidence=1.0, last_stamp=0.0)
    held = {"banana": banana}
    nav.perception = SimpleNamespace(add_listener=lambda fn: None, best=lambda name: held.get(name))
    nav.poses = SimpleNamespace(odom_at=lambda stamp: robot.odometry.pose)
    nav.approach("banana")
    fr = frame(Scene([]), robot.pose)
    for _ in range(3):
        nav.cycle(fr)
    assert nav._approach.state == "following" and nav.path, "approaching the estimate"
    held.clear()                                         # withdrawn
    nav.cycle(fr)
    assert nav._approach.state == "idle" and nav._job.phase in ("explore", "scan")
    assert not any(abs(w[0] - 2.5) < 0.6 and abs(w[1]) < 0.6 for w in nav.path[-1:]), nav.path
    assert not [e for e in seen if e["kind"] == "navigation" and e.get("result") == "reached"]
