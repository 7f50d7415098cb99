"""The grasp job on the fake drivers: misses are caught, e-stop stops the arm, bad requests move nothing."""

from __future__ import annotations

import math

import pytest

from fetchd.errors import CommandRejected
from fetchd.manipulation.manipulator import ManipulationError
from fetchd.manipulation.poses import named_pose

from .manip_rig import make_rig


def _arm_q(rig):
    return rig.robot.drivers["arm"].joint_state().as_dict()


def test_a_gripper_that_closes_fully_is_a_miss_and_every_attempt_is_reported(tmp_path):
    rig = make_rig(tmp_path)
    rig.manip.grasp("banana")
    rig.run(120, until=rig.results)
    (result,) = rig.results()
    assert result["result"] == "not_held" and result["cause"] == "not_held"
    assert [a["attempt"] for a in result["attempts"]] == [1, 2, 3]        # manipulation.max_attempts
    for a in result["attempts"]:
        signals = {s["name"]: s for s in a["verdict"]["signals"]}
        assert signals["aperture"]["vote"] == "not_held"                  # the fingers met nothing
        assert signals["moved"]["vote"] == "not_held"                     # it is still at its old place
    yaws = [a["yaw"] for a in result["attempts"]]
    gaps = [min(abs(a - b) % math.pi, math.pi - abs(a - b) % math.pi) for a, b in zip(yaws, yaws[1:])]
    assert all(g >= math.radians(19.9) for g in gaps), yaws                # each re-grasp at another yaw
    assert rig.manip.holding is None
    assert result["picture"] and (tmp_path / result["picture"].split("/")[-1]).exists()
    # the between-the-fingers look pans to the hand, beside the body on the left (at pan 0 the
    # carried object was out of view and a held banana on a table came out "uncertain")
    assert max(rig.pans) > math.radians(25)
    # the job ends with the arm stowed (back along its way out), not where the last attempt left it
    stow = named_pose(rig.manip.description, "stow")
    assert all(abs(_arm_q(rig)[j] - stow[j]) < 0.05 for j in stow), _arm_q(rig)
    assert "stowing the arm before giving up" in " ".join(e.get("note") or "" for e in rig.events)


def test_estop_during_the_descent_stops_the_arm_within_two_ticks(tmp_path):
    rig = make_rig(tmp_path)
    rig.manip.grasp("banana")
    rig.run(60, until=lambda: rig.manip._job is not None and rig.manip._job.phase == "descend")
    assert rig.manip._job.phase == "descend"
    rig.robot.loop.step()                                  # the descent is under way
    rig.robot.estop("test: e-stop mid-descent")
    rig.robot.loop.step()
    rig.robot.loop.step()                                  # two ticks
    held = _arm_q(rig)
    for _ in range(25):
        rig.robot.loop.step()
    assert _arm_q(rig) == pytest.approx(held, abs=1e-9)    # the arm holds where it was
    (result,) = rig.results()
    assert result["result"] == "failed" and result["cause"] == "estop"
    with pytest.raises(CommandRejected, match="e-stop"):
        rig.robot.move_arm(named_pose(rig.manip.description, "stow"))
    with pytest.raises(CommandRejected, match="e-stop"):
        rig.manip.grasp("banana")
    rig.run(1.0)
    assert _arm_q(rig) == pytest.approx(held, abs=1e-9)


def test_no_object_in_view_fails_not_found_after_the_head_sweep(tmp_path):
    rig = make_rig(tmp_path, look_timeout=3.0)
    rig.objects = ()
    rig.manip.grasp("banana")
    rig.run(20, until=rig.results)
    (result,) = rig.results()
    assert result["result"] == "failed" and result["cause"] == "not_found"
    assert len({round(t, 2) for t in rig.tilts}) >= 3                       # the head swept
    assert _arm_q(rig) == pytest.approx(named_pose(rig.manip.description, "stow"), abs=0.02)  # arm never moved


@pytest.mark.parametrize("name", ["carry", "handover", "stow"])
def test_named_arm_poses_are_reached(tmp_path, name):
    rig = make_rig(tmp_path)
    rig.manip.arm_pose(name)
    rig.run(20, until=rig.results)
    (result,) = rig.results()
    assert result["result"] == "reached", result
    assert _arm_q(rig) == pytest.approx(named_pose(rig.manip.description, name), abs=0.03)


def test_bad_requests_are_refused_and_move_nothing(tmp_path):
    rig = make_rig(tmp_path)
    before = _arm_q(rig)
    with pytest.raises(ManipulationError, match="must be one of stow, carry, handover"):
        rig.manip.arm_pose("wave")
    with pytest.raises(ManipulationError, match="holds nothing"):
        rig.manip.place(point=(0.4, 0.0, 0.0))
    with pytest.raises(ManipulationError):
        rig.manip.grasp("tag:")
    rig.run(1.0)
    assert _arm_q(rig) == pytest.approx(before, abs=1e-9)
    assert rig.results() == []


def test_a_new_request_replaces_the_job_with_its_own_event(tmp_path):
    rig = make_rig(tmp_path)
    rig.manip.grasp("banana")
    rig.run(1.0)
    rig.manip.arm_pose("stow")
    first = rig.results()[0]
    assert first["job"] == "grasp" and first["cause"] == "replaced"
    rig.run(20, until=lambda: len(rig.results()) > 1)
    assert rig.results()[1]["result"] == "reached"


def test_an_object_above_the_arms_top_down_reach_fails_too_high_at_once(tmp_path):
    """A 3 cm tall box on a 0.45 m table, 0.28 m ahead: its grasp point plans, but no pre-grasp
    above it is within the arm's top-down reach from anywhere, so no base move or re-search can
    help: ``too_high`` (the mission's "ungraspable"), without moving the arm towards it."""
    from fetchd.testing.grasp_scenes import Cuboid

    rig = make_rig(tmp_path, max_repositions=3)
    rig.objects = (Cuboid(0.28, 0.0, 0.45, 0.10, 0.04, 0.03, 0.0), Cuboid(0.55, 0.0, 0.0, 0.6, 1.0, 0.45))
    rig.manip.grasp("banana")
    rig.run(60, until=rig.results)
    (result,) = rig.results()
    assert result["result"] == "failed" and result["cause"] == "too_high", result["reason"]
    assert "pre-grasp" in result["reason"]
    assert [a["result"] for a in result["attempts"]] == ["too_high"]


def test_a_table_top_over_the_body_backs_the_base_out_before_the_arm_unfolds(tmp_path):
    """The approach left the body 6 cm under the table the banana is on (its edge 0.14 m ahead):
    unfolding, the arm would hit the top from below. The grasp backs the base out first."""
    from fetchd.testing.grasp_scenes import Cuboid

    rig = make_rig(tmp_path, max_repositions=1)
    rig.objects = (Cuboid(0.30, 0.0, 0.33, 0.10, 0.04, 0.03, 0.0), Cuboid(0.44, 0.0, 0.0, 0.6, 1.0, 0.33))
    rig.manip.grasp("banana")
    rig.run(20, until=lambda: any(e.get("phase") == "reposition" for e in rig.events))
    notes = [e.get("note", "") for e in rig.events if e.get("phase") == "reposition"]
    assert notes and "backing" in notes[0] and "out from under" in notes[0]
