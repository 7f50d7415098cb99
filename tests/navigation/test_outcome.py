"""Navigation outcomes: every failure carries a cause, and the cause travels with the reason."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from fetchd.drivers.types import Pose2D
from fetchd.errors import CommandRejected
from fetchd.navigation.commands import Command, failed, stop
from fetchd.navigation.job import Job
from fetchd.navigation.mapped import CREEP_TIMEOUT, MappedBehaviours
from fetchd.navigation.outcome import Cause, NavOutcome, parse_cause
from fetchd.navigation.params import section
from fetchd.testing.synthetic import Scene

from nav_helpers import cfg, frame, stub_navigator


def test_a_failed_command_needs_a_cause_and_only_it_has_one():
    assert failed(Cause.BLOCKED, "stuck").cause is Cause.BLOCKED
    with pytest.raises(ValueError, match="needs cause"):
        Command("failed", reason="no idea why")
    with pytest.raises(ValueError, match="takes no cause"):
        stop("reached", "there", cause=Cause.NOT_FOUND)


def test_an_outcome_round_trips_through_its_event_fields():
    lost = NavOutcome.failure(Cause.LOST_TARGET, "out of sight", "approach", "mapped")
    assert lost.to_dict() == {"job": "approach", "mode": "mapped", "result": "failed",
                              "cause": "lost_target", "reason": "out of sight"}
    assert NavOutcome.from_event({**lost.to_dict(), "kind": "navigation", "pose": {}}) == lost
    there = NavOutcome.success("within the standoff", "goto", "mapped")
    assert there.to_dict()["cause"] is None and NavOutcome.from_event(there.to_dict()) == there
    assert NavOutcome(False, "blocked", "x").cause is Cause.BLOCKED, "a value is read as its cause"


def test_inconsistent_or_unknown_outcomes_are_refused_with_what_is_allowed():
    with pytest.raises(ValueError, match="exactly when it failed"):
        NavOutcome(True, Cause.BLOCKED, "x")
    with pytest.raises(ValueError, match="exactly when it failed"):
        NavOutcome(False, None, "x")
    with pytest.raises(ValueError, match="unknown navigation cause 'lost'; expected one of not_found, "):
        parse_cause("lost")
    with pytest.raises(ValueError, match="not a navigation result"):
        NavOutcome.from_event({"state": "progress"})


def test_no_path_to_a_goto_goal_is_unreachable(tmp_path):
    nav, _, seen = stub_navigator(tmp_path)
    nav.goto(20.0, 0.0)                                   # unknown space: nothing to plan through
    job = nav._job
    nav._apply(job, nav._decide(job, frame(Scene([])), (), Pose2D()))
    ev = [e for e in seen if "result" in e][0]
    assert (ev["job"], ev["result"], ev["cause"]) == ("goto", "failed", "unreachable")
    assert ev["reason"].startswith("no path to (20.00, 0.00)")


def test_a_creep_that_stops_gaining_ground_is_unreachable():
    nav = SimpleNamespace(cfg=section(cfg()))
    job = Job("approach", "mapped", target=None, creep_best=1.0, creep_since=0.0)
    cmd = MappedBehaviours._creep(nav, job, Pose2D(), (1.0, 0.0), 5.0, CREEP_TIMEOUT + 0.1)
    assert cmd.kind == "failed" and cmd.cause is Cause.UNREACHABLE and "cannot get closer" in cmd.reason


def test_a_creep_stops_at_the_closing_gap_and_is_reached_when_the_arm_can_take_over():
    """An object 0.2 m in on a table: the creep stops with the table's edge closing_gap ahead of
    the body (the room it has to drive, :func:`travel_room`; the stowed arm must not go under the top). Within the standoff plus
    CLOSING_REACH that is reached; further out it only stops (and times out unreachable)."""
    from fetchd.navigation.mapped import CLOSING_REACH

    nav = SimpleNamespace(cfg=section(cfg()))
    gap = nav.cfg.closing_gap
    standoff = nav.cfg.standoff
    near = standoff + CLOSING_REACH - 0.02
    job = Job("approach", "mapped", target=None)
    cmd = MappedBehaviours._creep(nav, job, Pose2D(), (near, 0.0), gap - 0.005, 1.0)
    assert cmd.kind == "reached" and "as near as the obstacle" in cmd.reason
    job = Job("approach", "mapped", target=None)
    cmd = MappedBehaviours._creep(nav, job, Pose2D(), (near, 0.0), gap + 0.05, 1.0)
    assert cmd.kind == "drive" and cmd.linear > 0                 # room left: closing in
    job = Job("approach", "mapped", target=None)
    cmd = MappedBehaviours._creep(nav, job, Pose2D(), (standoff + CLOSING_REACH + 0.1, 0.0),
                                  gap - 0.005, 1.0)
    assert cmd.kind == "stop" and "while closing in" in cmd.reason


def test_a_refused_motion_and_a_failing_cycle_end_the_job_with_their_causes(tmp_path):
    nav, robot, seen = stub_navigator(tmp_path)

    def refuse(*args, **kw):
        raise CommandRejected("e-stop latched")
    robot.drive = refuse
    nav.explore("start")
    nav._apply(nav._job, Command("drive", 0.1, 0.0, 0.3, "go"))
    nav.explore("start")
    nav.cycle = lambda frame, detections: 1 / 0
    nav._safe_cycle(frame(Scene([])), ())
    causes = [(e["cause"], e["reason"]) for e in seen if "result" in e]
    assert causes[0] == ("rejected", "motion rejected: e-stop latched")
    assert causes[1][0] == "error" and "ZeroDivisionError" in causes[1][1]
    assert nav.status()["last_result"]["cause"] == "error"


def test_fetchctl_shows_the_cause_beside_the_reason():
    from fetchd.cli.nav_cmd import format_result
    ev = {"job": "approach", "mode": "vision", "result": "failed", "cause": "not_found",
          "reason": "target not seen in a full turn", "map": "/m.png",
          "fallback_from": {"mode": "mapped", "cause": "unreachable"}}
    assert format_result(ev) == ("approach failed (not_found, vision mode, after mapped mode: "
                                 "unreachable): target not seen in a full turn; map /m.png")
    assert format_result({"job": "goto", "mode": "mapped", "result": "reached", "cause": None,
                          "reason": "there"}) == "goto reached (mapped mode): there"


@pytest.mark.parametrize("edge,under", [(0.14, True), (0.30, False)])
def test_a_table_top_over_the_front_of_the_body_is_an_overhang(edge, under):
    """Depth over the footprint is the robot's own arm up to the stowed arm's top; a table top
    above it, over the front of the body, is something the base went under."""
    import math

    from fetchd.navigation.reactive import forward_clearance, overhang
    from fetchd.testing.grasp_scenes import Cuboid, look_at, render

    top = 0.33
    table = Cuboid(edge + 0.3, 0.0, 0.0, 0.6, 1.0, top)
    frame, _ = render([table], look_at((edge + 0.15, 0.0, top)), floor=True)
    nav = section(cfg())
    found = overhang(frame, nav, 0.29)
    if under:
        assert found <= nav.robot_radius
        assert forward_clearance(frame, nav).distance > nav.robot_radius, "the corridor alone misses it"
    else:
        assert found == math.inf
    assert overhang(frame, nav, top + 0.05) == math.inf, "nothing above the table top"
