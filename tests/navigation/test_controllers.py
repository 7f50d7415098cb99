"""Follower, approach and vision-mode state machines at their thresholds, with injected time;
the reactive depth check on analytic frames."""

import math

import pytest

from fetchd.drivers.types import Pose2D, wrap_angle
from fetchd.navigation.approach import Approach
from fetchd.navigation.commands import Command
from fetchd.navigation.outcome import Cause
from fetchd.navigation.follower import PathFollower
from fetchd.navigation.reactive import forward_clearance, travel_room
from fetchd.navigation.sighting import Sighting
from fetchd.testing.synthetic import Box, Scene

from nav_helpers import INTR, cfg, frame, wall_x

CX, FX = 319.5, 600.0


def seen(t, offset=0.0, world=(3.0, 0.0), rng=None, box=None):
    return Sighting(stamp=t, u=CX + offset, cx=CX, fx=FX, world=world, range=rng, box=box)


# -- follower ------------------------------------------------------------------------
def test_follower_drives_straight_turns_in_place_and_reaches():
    c = cfg()
    f = PathFollower(c)
    f.set_path([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)])
    cmd = f.update(0.0, Pose2D(0.0, 0.0, 0.0))
    assert cmd.kind == "drive" and cmd.linear == pytest.approx(c["cruise_speed"]) and cmd.angular == 0.0
    assert cmd.duration == c["command_duration"]
    cmd = f.update(0.1, Pose2D(0.5, 0.0, 0.0))
    assert cmd.linear == pytest.approx(c["cruise_speed"])
    cmd = f.update(0.2, Pose2D(0.9, 0.0, 0.0))            # within tolerance of (1, 0): next is (1, 1)
    assert cmd.linear == 0.0 and cmd.angular == pytest.approx(c["max_turn_rate"]), "90 deg: turn in place"
    assert f.update(0.3, Pose2D(1.0, 0.05, math.pi / 2)).linear > 0.0
    cmd = f.update(0.4, Pose2D(1.0, 0.9, math.pi / 2))
    assert cmd.kind == "reached" and cmd.goal == (1.0, 1.0) and not cmd.moving
    assert f.update(0.5, Pose2D(1.0, 0.9, math.pi / 2)).kind == "stop"


def test_follower_heading_control_is_proportional_and_bounded():
    c = cfg(heading_gain=1.5, max_turn_rate=1.0, rotate_in_place_deg=45.0)
    f = PathFollower(c)
    f.set_path([(0.0, 0.0), (10.0, 0.0)])
    small = f.update(0.0, Pose2D(0.0, 0.0, math.radians(-20)))
    assert small.angular == pytest.approx(1.5 * math.radians(20)) and small.linear > 0
    assert small.linear == pytest.approx(c["cruise_speed"] * math.cos(math.radians(20)))
    at = f.update(0.0, Pose2D(0.0, 0.0, math.radians(44.9)))
    assert at.linear > 0 and at.angular == -1.0
    past = f.update(0.0, Pose2D(0.0, 0.0, math.radians(45.1)))
    assert past.linear == 0.0 and past.angular == -1.0


def test_follower_slows_onto_the_last_waypoint():
    f = PathFollower(cfg(cruise_speed=0.3, waypoint_tolerance=0.1))
    f.set_path([(0.0, 0.0), (1.0, 0.0)])
    assert f.update(0.0, Pose2D(0.8, 0.0, 0.0)).linear == pytest.approx(0.2)


def test_reactive_stop_requests_a_replan_and_holds_until_a_new_path():
    f = PathFollower(cfg(reactive_stop_dist=0.4))
    f.set_path([(0.0, 0.0), (3.0, 0.0)])
    assert f.update(0.0, Pose2D(), clearance=0.41).kind == "drive"
    cmd = f.update(0.1, Pose2D(), clearance=0.39)
    assert cmd.kind == "replan" and not cmd.moving and "0.39 m ahead" in cmd.reason
    assert f.update(0.2, Pose2D(), clearance=5.0).kind == "stop", "stays stopped until replanned"
    f.set_path([(0.0, 0.0), (0.0, 3.0)])
    assert f.update(0.3, Pose2D(), clearance=5.0).kind == "drive"


def test_follower_without_a_path_stops():
    cmd = PathFollower(cfg()).update(0.0, Pose2D())
    assert cmd.kind == "stop" and cmd.reason == "no path"


def test_command_kinds_are_checked_and_angles_wrap():
    with pytest.raises(ValueError, match="unknown command kind 'fly'"):
        Command("fly")
    assert abs(wrap_angle(3 * math.pi)) == pytest.approx(math.pi)      # ±π: the same heading
    assert wrap_angle(-math.pi / 2 - 2 * math.pi) == pytest.approx(-math.pi / 2)


# -- approach ------------------------------------------------------------------------
def test_approach_plans_on_first_estimate_then_follows():
    a = Approach(cfg())
    assert a.update(0.0, Pose2D(), None).kind == "stop" and a.state == "idle"
    cmd = a.update(0.1, Pose2D(), seen(0.1))
    assert cmd.kind == "plan" and cmd.goal == (3.0, 0.0) and a.state == "following"
    assert a.update(0.2, Pose2D(), None).kind == "follow"
    assert a.update(0.3, Pose2D(), seen(0.3, offset=60.0)).kind == "follow", "60 px is not yet drift"


def test_approach_drift_stops_rotates_and_replans_with_hysteresis():
    c = cfg(drift_stop_px=60, drift_resume_px=40, align_turn_rate=0.4)
    a = Approach(c)
    a.update(0.0, Pose2D(), seen(0.0))
    cmd = a.update(0.1, Pose2D(), seen(0.1, offset=61.0, world=(3.0, -0.5)))
    assert a.state == "aligning" and cmd.kind == "drive" and cmd.linear == 0.0
    expect = 1.5 * math.atan2(61.0, FX)                  # heading_gain x bearing, under the 0.4 cap
    assert cmd.angular == pytest.approx(-expect), "target right of centre: turn clockwise, proportionally"
    assert a.update(0.2, Pose2D(), None).angular == pytest.approx(-expect), "keeps turning between frames"
    assert a.update(0.3, Pose2D(), seen(0.3, offset=41.0)).kind == "drive", "41 px: not yet re-centred"
    cmd = a.update(0.4, Pose2D(), seen(0.4, offset=40.0, world=(2.9, -0.4)))
    assert cmd.kind == "plan" and cmd.goal == (2.9, -0.4) and a.state == "following"
    left = Approach(c)
    left.update(0.0, Pose2D(), seen(0.0))
    assert left.update(0.1, Pose2D(), seen(0.1, offset=-80.0)).angular == pytest.approx(1.5 * math.atan2(80.0, FX))
    far = Approach(c)
    far.update(0.0, Pose2D(), seen(0.0))
    assert far.update(0.1, Pose2D(), seen(0.1, offset=-300.0)).angular == pytest.approx(0.4), "capped"


def _align_loop(with_heading: bool, age_frames: int = 5, every: int = 3, seconds: float = 30.0):
    """The approach re-centring a target 15 deg off, in closed loop: the base turns at the
    commanded rate, a frame comes every 0.2 s, every ``every``-th has a detection, and each
    sighting arrives ``age_frames`` frames after its capture (camera latency, and perception
    behind under load). Returns how many times it re-centred (aligning, then following) and the
    true heading error (rad) at the end."""
    fx = 277.0                                            # 320 px wide at about 60 deg
    a = Approach(cfg(drift_stop_px=60, drift_resume_px=40, align_turn_rate=0.4))
    aim, dt = math.radians(15.0), 0.2
    theta, history, t, k, centred, before = 0.0, [], 0.0, 0, 0, None
    a.update(0.0, Pose2D(), Sighting(0.0, 160.0, 160.0, fx, (3.0, 0.0)))   # confirmed: following
    while t < seconds:
        t, k = t + dt, k + 1
        history.append(theta)
        s = None
        if len(history) > age_frames and k % every == 0:
            then = history[-1 - age_frames]               # the heading when this frame was captured
            offset = -fx * math.tan(wrap_angle(aim - then))
            s = Sighting(t - age_frames * dt, 160.0 + offset, 160.0, fx, (3.0, 0.5),
                         heading=then if with_heading else None)
        cmd = a.update(t, Pose2D(0.0, 0.0, theta), s)
        centred += before == "aligning" and a.state == "following"
        before = a.state
        theta += (cmd.angular if cmd.kind == "drive" else 0.0) * dt    # following: the path's business
    return centred, wrap_angle(aim - theta)


def test_approach_re_centres_on_the_map_heading_of_a_late_sighting():
    """Sightings a second old: turning by the last frame's pixels until the next one overshoots
    the window, re-centres on a stale frame and starts again (random world 2, knobs on: 580 s
    swinging 5 m from the banana); turning onto the map heading the sighting gives, against the
    live pose, and waiting there for a fresh frame, re-centres once and stays centred."""
    centred, error = _align_loop(with_heading=True)
    assert centred == 1 and abs(error) <= math.atan2(40.0, 277.0), (centred, math.degrees(error))
    centred, _ = _align_loop(with_heading=False)
    assert centred >= 5, "without the capture heading the same loop swings (the case the aim fixes)"
    s = Sighting(stamp=0.0, u=CX + 100.0, cx=CX, fx=FX, heading=0.5)
    assert s.aim == pytest.approx(0.5 - math.atan2(100.0, FX)), "right of centre: a heading clockwise of it"
    assert Sighting(stamp=0.0, u=CX, cx=CX, fx=FX).aim is None


def test_approach_replans_on_request():
    a = Approach(cfg())
    a.update(0.0, Pose2D(), seen(0.0))
    a.request_replan()
    cmd = a.update(0.1, Pose2D(), seen(0.1, world=(2.8, 0.1)))
    assert cmd.kind == "plan" and cmd.goal == (2.8, 0.1)


def test_approach_replans_when_the_estimate_jumps():
    """Refinement moves an estimate centimetres and the path stands; a jump (perception withdrew
    one estimate for another) plans to the new place rather than finish a path to the old."""
    a = Approach(cfg())
    a.update(0.0, Pose2D(), seen(0.0, world=(3.0, 0.0)))
    assert a.update(0.1, Pose2D(), seen(0.1, world=(3.2, 0.1))).kind == "follow", "0.22 m: refinement"
    cmd = a.update(0.2, Pose2D(), seen(0.2, world=(4.6, -0.4)))
    assert cmd.kind == "plan" and cmd.goal == (4.6, -0.4) and "moved 1.49 m" in cmd.reason
    assert a.update(0.3, Pose2D(), seen(0.3, world=(4.6, -0.4))).kind == "follow"


def test_approach_reaches_at_the_standoff():
    a = Approach(cfg(standoff=0.35))
    a.update(0.0, Pose2D(), seen(0.0, world=(1.0, 0.0)))
    assert a.update(0.1, Pose2D(0.64, 0.0), None).kind == "follow"      # 0.36 m away
    cmd = a.update(0.2, Pose2D(0.66, 0.0), None)                        # 0.34 m away
    assert cmd.kind == "reached" and a.state == "reached" and "0.35 m standoff" in cmd.reason
    assert a.update(5.0, Pose2D(), None).kind == "reached", "terminal"


def test_approach_fails_when_the_target_is_lost():
    a = Approach(cfg(target_lost_timeout=3.0))
    a.update(0.0, Pose2D(), seen(0.0))
    assert a.update(3.0, Pose2D(), None).kind == "follow"
    cmd = a.update(3.01, Pose2D(), None)
    assert cmd.kind == "failed" and cmd.cause is Cause.LOST_TARGET and "not seen for 3.0 s" in cmd.reason
    assert a.update(9.0, Pose2D(), None).cause is Cause.LOST_TARGET, "terminal, with its cause"


def test_approach_waits_for_a_localised_sighting():
    a = Approach(cfg())
    cmd = a.update(0.0, Pose2D(), seen(0.0, world=None))
    assert cmd.kind == "stop" and "not localised" in cmd.reason
    assert a.update(0.1, Pose2D(), seen(0.1)).kind == "plan"


# vision mode: tests/navigation/test_vision.py


# -- reactive check ---------------------------------------------------------------------
def test_forward_clearance_sees_an_obstacle_in_the_corridor_only():
    c = cfg(footprint_margin=0.075, reactive_corridor_margin=0.05, reactive_stop_dist=0.4)   # radius 0.25
    near = forward_clearance(frame(Scene([Box(0.35, 0.5, -0.1, 0.1, 0.0, 0.5)])), c)
    assert near.blocked and near.distance == pytest.approx(0.35, abs=0.01)
    aside = forward_clearance(frame(Scene([Box(0.35, 0.5, 0.4, 0.6, 0.0, 0.5)])), c)
    assert not aside.blocked and math.isinf(aside.distance), "beside the corridor"
    wall = forward_clearance(frame(Scene([wall_x(2.0)])), c)
    assert not wall.blocked and wall.distance == pytest.approx(2.0, abs=0.01)
    low = forward_clearance(frame(Scene([Box(0.35, 0.5, -0.1, 0.1, 0.0, 0.05)])), c)
    assert not low.blocked, "below the obstacle band"


def test_forward_clearance_excludes_the_target_box():
    c = cfg(reactive_stop_dist=0.4)
    f = frame(Scene([Box(0.35, 0.5, -0.1, 0.1, 0.0, 0.5)]))
    full = (0, 0, INTR.width, INTR.height)
    assert forward_clearance(f, c).blocked and not forward_clearance(f, c, exclude_box=full).blocked


def test_travel_room_is_where_the_round_body_touches_not_the_corridor_s_corner():
    """A wall face 0.5 m ahead, seen with the robot turned 25° off square: the corridor's corner
    meets it well before the round body would; square on, the two agree."""
    c = cfg(reactive_stop_dist=0.4)
    r = c["robot_radius"]
    square = frame(Scene([wall_x(0.5)]))
    assert travel_room(square, c) == pytest.approx(0.5 - r, abs=0.01)
    assert travel_room(square, c) == pytest.approx(forward_clearance(square, c).distance - r, abs=0.01)
    turned = frame(Scene([wall_x(0.5)]), Pose2D(0.0, 0.0, math.radians(25.0)))
    room, corner = travel_room(turned, c), forward_clearance(turned, c).distance - r
    body = 0.5 / math.cos(math.radians(25.0)) - r / math.cos(math.radians(25.0))   # centre line to contact
    assert room == pytest.approx(body, abs=0.015)
    assert room > corner + 0.03
    assert math.isinf(travel_room(frame(Scene([Box(0.35, 0.5, 0.4, 0.6, 0.0, 0.5)])), c)), "beside the body"


def test_after_a_reactive_stop_the_next_path_is_turned_onto_before_driving():
    """27 degrees off the first leg the follower drives at once, turning as it goes; after a
    reactive stop it first turns in place to within ALIGN_TOLERANCE (the drive-and-turn swung the
    corridor into the table top it had stopped at, 65 times in 30 s in random world 17)."""
    from fetchd.navigation.follower import ALIGN_TOLERANCE
    c = cfg()
    path = [(0.0, 0.0), (math.cos(math.radians(27.0)), math.sin(math.radians(27.0)))]
    f = PathFollower(c)
    f.set_path(path)
    assert f.update(0.0, Pose2D(0.0, 0.0, 0.0)).linear > 0.0, "an ordinary path: drive and turn"
    f.halt_for_obstacle()
    assert f.update(0.1, Pose2D(0.0, 0.0, 0.0)).kind == "stop", "no path until the replan"
    f.set_path(path)
    theta = 0.0
    for k in range(100):
        cmd = f.update(0.2 + 0.1 * k, Pose2D(0.0, 0.0, theta))
        if cmd.linear > 0.0:
            break
        assert cmd.kind == "drive" and cmd.angular > 0.0, cmd
        theta += cmd.angular * 0.1
    assert abs(math.radians(27.0) - theta) <= ALIGN_TOLERANCE + 1e-9 and k > 0
    f.set_path(path)                       # the path after that is an ordinary one again
    assert f.update(20.0, Pose2D(0.0, 0.0, 0.0)).linear > 0.0
