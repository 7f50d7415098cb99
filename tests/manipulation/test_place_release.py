"""Drops into a tag bin, release verification and frameless cycles, on the fake arm and a manual clock.

The fake gripper goes wherever it is told; a finger caught on a bin's rim or
an object wedged between the fingers is made by clamping the aperture the
manipulator reads (its one view of the gripper) until the grasp point has
risen clear of the place point — or for good.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest

from fetchd.description import grasp_pose
from fetchd.drivers.types import Pose2D
from fetchd.manipulation.bin_look import SIDE_BEARING
from fetchd.manipulation.placing import BIN_MIDDLE_BEHIND, BIN_MIN_BEHIND, PLACE_YAWS, RELEASE_OPENS, PlaceError
from fetchd.manipulation.poses import named_pose, pose_height
from fetchd.manipulation.ticker import FRAME_LATE, TICK_S

from .manip_rig import make_rig

HELD = {"target": "banana", "plan": {"yaw": 0.0}, "support_z": 0.0, "grasp_z": 0.02, "close_target": 0.035}
WEDGED = 0.0534          # where the fingers stopped in the failing bin run, m


class TagPerception:
    """A perception that sees tag 0 at ``position`` (world frame = base frame at the origin), now on
    ``clock`` (or ``age`` seconds ago)."""

    def __init__(self, position, clock, age: float = 0.0, seen_from=None) -> None:
        self.position, self.clock, self.age, self.seen_from = position, clock, age, seen_from

    def best(self, key: str):
        if key != "tag:0":
            return None
        return SimpleNamespace(position=self.position, last_stamp=self.clock.now() - self.age,
                               seen_from=self.seen_from)


def _holding(tmp_path, tag=(0.25, 0.0, 0.15)):
    rig = make_rig(tmp_path)
    rig.manip.perception = TagPerception(tag, rig.clock)
    rig.manip.holding = dict(HELD)
    for _ in range(50):                        # the fingers closed on it
        rig.robot.set_gripper(HELD["close_target"], 0.1, source="test")
        rig.robot.loop.step()
    assert rig.robot.drivers["arm"].gripper().aperture == pytest.approx(HELD["close_target"], abs=1e-3)
    return rig


def _grasp_z(rig) -> float:
    q = rig.robot.drivers["arm"].joint_state().as_dict()
    return float(grasp_pose(rig.manip.description.arm, q)[2, 3])


def _clamp(rig, limit: float, until=lambda rig: False) -> None:
    """The manipulator reads the gripper no wider than ``limit`` until ``until(rig)``."""
    real = rig.manip.readings

    def readings():
        joints, gripper = real()
        if not until(rig):
            gripper = dataclasses.replace(gripper, aperture=min(gripper.aperture, limit))
        return joints, gripper
    rig.manip.readings = readings


def _run(rig, seconds: float = 30.0) -> dict:
    """Frameless cycles only (the ticker's), with control ticks between: one result."""
    end = rig.clock.now() + seconds
    while not rig.results() and rig.clock.now() < end:
        rig.manip.ticker.tick(rig.clock.now())
        stop = rig.clock.now() + TICK_S
        while rig.clock.now() < stop - 1e-9:
            rig.robot.loop.step()
    (result,) = rig.results()
    return result


# -- where a drop goes ----------------------------------------------------------------------------
def test_a_drop_aims_at_the_bins_middle_above_the_rim_with_the_closing_line_at_the_bin(tmp_path):
    rig = _holding(tmp_path, tag=(0.22, 0.12, 0.15))
    rig.manip.place(target="tag:0")
    job = rig.manip._job
    x, y, z = job.place_point
    r_tag = math.hypot(0.22, 0.12)
    assert math.hypot(x, y) - r_tag == pytest.approx(BIN_MIDDLE_BEHIND, abs=1e-6)
    assert math.atan2(y, x) == pytest.approx(math.atan2(0.12, 0.22), abs=1e-6)        # straight behind the tag
    tips = rig.manip.description.arm.gripper.finger_length / 2
    assert z == pytest.approx(rig.manip.cfg.drop_height + max(0.02, tips))
    # the fingers close along the line to the bin: a long object lies along its rim
    yaw = job.line[-1].yaw
    assert math.sin(yaw - math.atan2(y, x)) == pytest.approx(0.0, abs=1e-6)


def test_a_floor_place_lays_a_long_object_across_the_robot_s_front(tmp_path):
    """The held grasp's yaw (here 60°, from where the object was picked) would set the object down
    pointing back at the body; the floor place closes along the line from the body's centre first,
    as a bin drop does, so a long object lies across the front."""
    rig = _holding(tmp_path)
    rig.manip.holding = {**rig.manip.holding, "plan": {**rig.manip.holding["plan"], "yaw": math.radians(60.0)}}
    rig.manip.place(point=(0.30, 0.05, 0.0))
    job = rig.manip._job
    rig.manip._phase_place_above(job, None, None, rig.clock.now())      # plans the descent
    assert job.line, "the descent onto the point is planned"
    assert math.sin(job.line[-1].yaw - math.atan2(0.05, 0.30)) == pytest.approx(0.0, abs=1e-6)
    assert _run(rig)["result"] == "placed"


def test_a_bin_at_the_edge_of_reach_gets_a_nearer_drop_never_a_lower_one(tmp_path):
    rig = _holding(tmp_path, tag=(0.34, 0.0, 0.15))
    rig.manip.place(target="tag:0")
    x, y, z = rig.manip._job.place_point
    behind = x - 0.34
    assert BIN_MIN_BEHIND - 1e-9 <= behind < BIN_MIDDLE_BEHIND
    assert z >= rig.manip.cfg.drop_height + 0.025 - 1e-9
    with pytest.raises(PlaceError, match="no top-down descent"):      # the deepest point it reaches
        rig.manip._place_line((x + 0.01, y, z), (0.0,) + PLACE_YAWS)


def test_a_bin_too_far_for_a_drop_above_its_rim_is_refused_with_the_reason(tmp_path):
    rig = _holding(tmp_path, tag=(0.50, 0.0, 0.15))
    with pytest.raises(PlaceError, match="drop_height = 0.35 m, above its rim.*move the base nearer"):
        rig.manip.place(target="tag:0")
    assert rig.manip.holding is not None


def test_a_bin_not_seen_lately_is_looked_for_where_it_was_and_not_dropped_into_blind(tmp_path):
    """The tag last seen 30 s ago: the map may have drifted since (a warped map once dropped a
    banana 2.6 m from the bin and called it delivered), so the drop needs the tag in view. The
    place turns the head to where the tag was seen, then the base to see it past the arm; the
    tag not seen again, it fails ``not_found`` with the arm where it was and the object still held."""
    rig = _holding(tmp_path)
    rig.manip.perception = TagPerception((0.25, 0.2, 0.15), rig.clock, age=30.0)
    before = rig.robot.drivers["arm"].joint_state().as_dict()
    rig.manip.place(target="tag:0")
    assert rig.manip._job.phase == "place_look"
    result = _run(rig)
    assert result["result"] == "failed" and result["cause"] == "not_found", result
    assert "not in view after looking" in result["reason"] and "approach it again" in result["reason"]
    assert rig.manip.holding is not None
    assert rig.robot.drivers["arm"].joint_state().as_dict() == before
    pan = rig.robot.drivers["head"].state().pan
    # with no map to back up on, it turned to look past the arm, the head on the old sighting
    assert pan == pytest.approx(-SIDE_BEARING, abs=0.06)


def test_a_bin_seen_again_from_the_look_gets_its_drop(tmp_path):
    rig = _holding(tmp_path)
    perception = rig.manip.perception = TagPerception((0.25, 0.0, 0.15), rig.clock, age=12.0)
    rig.manip.place(target="tag:0")
    rig.manip.ticker.tick(rig.clock.now())
    assert rig.manip._job.phase == "place_look"
    perception.age = 0.0                                   # the tag comes into view
    result = _run(rig)
    assert result["result"] == "placed", result
    notes = [e.get("note") for e in rig.events if e.get("state") == "progress" and e.get("phase") == "place_above"]
    assert notes == ["tag:0 in view again"]
    assert rig.manip.holding is None


class SeenFrom(TagPerception):
    """Tag 0, last seen 12 s ago, until ``seen(pose)`` says the robot's pose shows it: seen then,
    and from there on last seen then, from there (a tracker's ``last_stamp``, ``seen_from``)."""

    def __init__(self, rig, seen) -> None:
        super().__init__((0.3, 0.0, 0.15), rig.clock, age=12.0)
        self.rig, self.seen, self.start = rig, seen, rig.robot.pose
        self.seen_at = rig.clock.now() - 12.0

    def best(self, key: str):
        pose = self.rig.robot.pose
        if self.seen(self.start, pose):
            self.seen_at, self.seen_from = self.rig.clock.now(), pose
        self.age = self.rig.clock.now() - self.seen_at
        return super().best(key)


def test_a_tag_hidden_by_the_arm_at_the_bin_is_seen_with_the_base_turned_and_the_drop_follows(tmp_path):
    """The carry pose's forearm hides a tag at the drop distance (random world 5: "not in view after
    looking 4 s"). The base turns in place until the head, panned to the old sighting, looks 58°
    right of the heading, past the elbow's end; seen there, it turns back and drops."""
    rig = _holding(tmp_path)
    rig.manip.perception = SeenFrom(rig, lambda start, pose: pose.theta - start.theta >= math.radians(50))
    start = rig.robot.pose
    rig.manip.place(target="tag:0")
    assert rig.manip._job.phase == "place_look"
    turned = []
    result = _run_watching(rig, lambda: turned.append(rig.robot.pose.theta - start.theta))
    assert result["result"] == "placed", result
    assert math.radians(49) <= max(turned) <= math.radians(62), "turned until seen, not past"
    assert abs(rig.robot.pose.theta - start.theta) <= math.radians(2.5), "turned back before the drop"
    assert math.hypot(rig.robot.pose.x - start.x, rig.robot.pose.y - start.y) < 0.01, "turned in place"
    notes = [e.get("note") or "" for e in rig.events if e.get("state") == "progress"]
    assert any("in view again turned +" in n for n in notes), notes
    assert "tag:0 seen again; facing the bin again" in notes


def test_a_tag_never_seen_again_fails_with_the_base_stopped_where_it_turned(tmp_path):
    rig = _holding(tmp_path)
    rig.manip.perception = SeenFrom(rig, lambda start, pose: False)
    rig.manip.place(target="tag:0")
    result = _run_watching(rig, lambda: None)
    assert result["result"] == "failed" and result["cause"] == "not_found", result
    assert "nor with the base turned to see it beside the arm" in result["reason"]
    assert rig.manip.holding is not None
    after = rig.robot.pose
    for _ in range(100):                        # 2 s more: the base stays where it stopped
        rig.robot.loop.step()
    assert abs(rig.robot.pose.theta - after.theta) < math.radians(0.5)


def _run_watching(rig, watch, seconds: float = 40.0) -> dict:
    """:func:`_run`, calling ``watch`` every tick."""
    end = rig.clock.now() + seconds
    while not rig.results() and rig.clock.now() < end:
        rig.manip.ticker.tick(rig.clock.now())
        watch()
        stop = rig.clock.now() + TICK_S
        while rig.clock.now() < stop - 1e-9:
            rig.robot.loop.step()
    (result,) = rig.results()
    return result


@pytest.mark.parametrize("age", [8.0, 35.0])
@pytest.mark.parametrize("moved, turned, phase", [(0.05, 0.0, "place_above"), (0.7, 0.0, "place_above"),
                                                  (1.5, 0.0, "place_look"), (0.05, 61.0, "place_look")])
def test_an_older_sighting_serves_a_robot_that_has_stood_at_the_bin_since(tmp_path, age, moved, turned, phase):
    """The tag leaves the view in an approach's last stretch (the carry pose's forearm hides it from
    about 0.7 m in): seen 8 s ago, or 35 s ago (past the pose buffer's 10 s: random world 2), by a
    robot that has moved 5 cm or 0.7 m since, the drop goes ahead; moved 1.5 m or turned 61° since
    (by the sighting's own ``seen_from``), the place looks for it again."""
    rig = _holding(tmp_path)
    here = rig.robot.pose
    rig.manip.perception = TagPerception((0.25, 0.0, 0.15), rig.clock, age=age,
                                         seen_from=Pose2D(here.x - moved, here.y,
                                                          here.theta - math.radians(turned)))
    rig.manip.place(target="tag:0")
    assert rig.manip._job.phase == phase


def test_a_drop_into_the_bin_opens_and_retreats(tmp_path):
    rig = _holding(tmp_path)
    rig.manip.place(target="tag:0")
    result = _run(rig)
    assert result["result"] == "placed" and "retreated" in result["reason"], result
    assert rig.manip.holding is None


# -- verifying the release ------------------------------------------------------------------------
def test_fingers_stopped_short_by_the_rim_are_judged_after_the_retreat_up(tmp_path):
    rig = _holding(tmp_path)
    rig.manip.place(target="tag:0")
    drop_z = rig.manip._job.place_point[2]
    _clamp(rig, WEDGED, until=lambda rig: _grasp_z(rig) > drop_z + 0.02)
    result = _run(rig)
    assert result["result"] == "placed", result
    assert "stopped at 53.4 mm" in result["reason"] and "lifted clear" in result["reason"]
    assert rig.manip.holding is None
    assert _grasp_z(rig) > drop_z + 0.02


def test_an_object_that_stays_between_the_open_fingers_is_still_held(tmp_path):
    rig = _holding(tmp_path)
    rig.manip.place(target="tag:0")
    _clamp(rig, WEDGED)
    result = _run(rig)
    assert result["result"] == "failed" and result["cause"] == "still_held", result
    assert "after the retreat" in result["reason"]
    assert rig.manip.holding is not None                      # still counted as held


def test_a_release_opens_again_before_it_says_still_held(tmp_path):
    rig = _holding(tmp_path)
    rig.manip.release()
    _clamp(rig, WEDGED)
    result = _run(rig)
    assert result["result"] == "failed" and result["cause"] == "still_held", result
    assert f"after {RELEASE_OPENS} opens" in result["reason"]
    assert rig.manip.holding is not None


def test_a_release_whose_first_open_stopped_short_succeeds_on_the_second(tmp_path):
    rig = _holding(tmp_path)
    rig.manip.release()
    opens = lambda rig: rig.manip._job is None or rig.manip._job.opens > 1      # noqa: E731
    _clamp(rig, WEDGED, until=opens)
    result = _run(rig)
    assert result["result"] == "placed" and "open 2 times" in result["reason"], result
    assert rig.manip.holding is None


# -- frameless cycles --------------------------------------------------------------------------------
def test_the_ticker_cycles_a_release_only_once_frames_are_late(tmp_path):
    rig = _holding(tmp_path)
    rig.manip.release()
    t0 = rig.clock.now()
    assert not rig.manip.ticker.tick(t0 + FRAME_LATE / 2)             # a frame may still come
    rig.manip.cycle(*rig.frame())                                    # one does
    rig.clock.advance(FRAME_LATE * 0.9)
    assert not rig.manip.ticker.tick(rig.clock.now())
    rig.clock.advance(FRAME_LATE * 0.2)
    assert rig.manip.ticker.tick(rig.clock.now())                    # late: the ticker cycles
    result = _run(rig, seconds=2.0)
    assert result["result"] == "placed", result
    assert rig.manip.status()["frameless_cycles"] >= 2


def test_the_ticker_leaves_phases_that_need_the_camera_alone(tmp_path):
    rig = make_rig(tmp_path)
    rig.manip.grasp("banana")                       # look: needs frames
    rig.clock.advance(5 * FRAME_LATE)
    assert not rig.manip.ticker.tick(rig.clock.now())
    assert rig.manip._job.phase == "look" and rig.manip.ticker.ticks == 0


def test_a_named_pose_is_reached_on_frameless_cycles(tmp_path):
    rig = make_rig(tmp_path)
    rig.manip.arm_pose("handover")
    result = _run(rig)
    assert result["result"] == "reached", result


# -- the hand-over pose and the person ---------------------------------------------------------------
#: the simulated person's torso and arms reach this far in front of their centre (m)
PERSON_FRONT = 0.12
#: a held object may stick out this far beyond the finger tips towards the person (m)
OBJECT_OUT = 0.10


def test_the_handover_pose_keeps_the_gripper_and_object_clear_of_the_person_at_handover_distance(tmp_path):
    rig = make_rig(tmp_path)
    desc = rig.manip.description
    x, y, z = pose_height(desc, named_pose(desc, "handover"))
    tips = x + desc.arm.gripper.finger_length / 2
    nav = rig.robot.config["navigation"]
    nearest = nav["person_standoff"] - nav["standoff_margin"]          # where the approach aims
    assert tips + OBJECT_OUT + 0.1 <= nearest - PERSON_FRONT, (tips, nearest)
    assert abs(y) < 0.02 and 0.6 <= z <= 1.0


def test_a_place_after_the_object_fell_out_on_the_way_is_refused_and_forgets_it(tmp_path):
    """The fingers held the banana at 4 cm; by the bin they have closed to the commanded 3.5 cm: it
    fell out. The drop is refused as ObjectLost (the mission then says dropped, not delivered),
    nothing moves, and the manipulator no longer claims to hold it."""
    from fetchd.manipulation.outcome import ObjectLost
    rig = _holding(tmp_path)
    rig.manip.holding = dict(HELD, plan={"yaw": 0.0, "width": 0.040}, aperture=0.040)
    moves = rig.robot.drivers["arm"].joint_state().as_dict()
    with pytest.raises(ObjectLost, match="fell out on the way"):
        rig.manip.place(target="tag:0")
    assert rig.manip.holding is None
    assert rig.robot.drivers["arm"].joint_state().as_dict() == moves


def test_a_gap_that_read_nothing_when_the_grasp_was_verified_cannot_tell_a_drop(tmp_path):
    """The camera verified the grasp with the fingers at the commanded 3.5 cm (a thin part of the
    banana): the same gap on the way says nothing new, so it is no drop (random worlds 3 and 6 went
    back to search for the banana still in the hand)."""
    rig = _holding(tmp_path)
    rig.manip.holding = dict(HELD, plan={"yaw": 0.0, "width": 0.036}, aperture=0.0352)
    rig.manip.ensure_still_held("on the way")
    assert rig.manip.holding is not None
    assert rig.manip.place(target="tag:0")["job"]


def test_a_place_with_the_object_still_between_the_fingers_goes_ahead(tmp_path):
    rig = _holding(tmp_path)
    for _ in range(50):                        # the banana holds the fingers 4 cm apart
        rig.robot.set_gripper(0.040, 0.1, source="test")
        rig.robot.loop.step()
    rig.manip.holding = dict(HELD, plan={"yaw": 0.0, "width": 0.040}, aperture=0.040)
    assert rig.manip.place(target="tag:0")["job"]
