"""Vision mode's search without a map: the coverage memory, doorways in a scan, the leg choice,
and the controller driven on injected time — by hand-made inputs, and in a tiny two-room world
whose corridor depths and sightings come from ray casting (so the search has to find the door)."""

import math

import pytest

from fetchd.drivers.types import Pose2D, wrap_angle
from fetchd.navigation.coverage import CoverageMemory
from fetchd.navigation.outcome import Cause
from fetchd.navigation.sighting import Sighting
from fetchd.navigation.vision import (CLOSE_RANGE, DETOUR_TIME, DRIVE_STALL_S, MAX_DETOURS, ROAM_ALIGNED,
                                     VisionNavigator)
from fetchd.navigation.vision_openings import openings
from fetchd.navigation.vision_roam import choose_leg

from nav_helpers import cfg

CX, FX = 319.5, 600.0


def seen(t, offset=0.0, world=(3.0, 0.0), rng=None, box=None):
    return Sighting(stamp=t, u=CX + offset, cx=CX, fx=FX, world=world, range=rng, box=box)


def kinematic(pose, cmd, dt):
    th = pose.theta + cmd.angular * dt
    return Pose2D(pose.x + cmd.linear * dt * math.cos(th), pose.y + cmd.linear * dt * math.sin(th),
                  wrap_angle(th))


def room_profile(walls=2.0, door_at=None, door_depth=6.0, step_deg=6):
    """A scan in a room whose walls are ``walls`` m away all round, with a doorway at ``door_at``."""
    views = []
    for k in range(0, 360, step_deg):
        h = wrap_angle(math.radians(k))
        d = walls
        if door_at is not None and abs(wrap_angle(h - door_at)) < math.radians(4):
            d = door_depth
        views.append((h, d))
    return views


# -- the coverage memory -----------------------------------------------------------------
def test_coverage_marks_what_a_look_passes_over_within_its_range():
    m = CoverageMemory(cell=1.0, see_range=3.5)
    assert m.unseen_along(0.5, 0.5, 0.0, 5.0) == 6        # cells 0..5 along +x (5.5 m sampled to 5 m)
    m.look(0.5, 0.5, 0.0, depth=2.0)                      # a wall 2 m on: seen up to it only
    assert m.unseen_along(0.5, 0.5, 0.0, 5.0) == 3
    m.look(0.5, 0.5, 0.0)                                 # an open corridor: seen to see_range
    assert m.unseen_along(0.5, 0.5, 0.0, 5.0) == 1
    assert m.unseen_along(0.5, 0.5, math.pi / 2, 2.0) == 2, "another heading is still unseen"
    assert m.stood_at(0.7, 0.2) == 0
    m.stand(0.5, 0.5)
    m.stand(0.9, 0.1)
    assert m.stood_at(0.7, 0.2) == 2 and m.stood_at(1.5, 0.5) == 0
    assert m.unseen_near(10.5, 10.5, 1.0) == 5 and m.unseen_near(0.5, 0.5, 0.0) == 0


def test_coverage_rejects_bad_sizes():
    with pytest.raises(ValueError, match="positive"):
        CoverageMemory(cell=0.0)
    with pytest.raises(ValueError, match="see_range"):
        CoverageMemory(see_range=math.inf)


# -- openings -------------------------------------------------------------------------------
def test_a_narrow_deep_heading_between_walls_is_a_doorway():
    door = math.radians(90)
    found = openings(room_profile(walls=2.0, door_at=door), need=0.8)
    doors = [o for o in found if o.doorway]
    assert doors and all(abs(wrap_angle(o.heading - door)) < math.radians(4) for o in doors)
    assert doors[0].door_dist == pytest.approx(2.0) and doors[0].depth == 6.0
    assert len(found) == 60, "every heading clear of 0.8 m is an opening, the walls too"
    assert not any(o.doorway for o in openings(room_profile(walls=2.0), need=0.8))


def test_openings_cap_infinite_depths_and_measure_margins():
    views = [(math.radians(k), math.inf if 0 <= k <= 60 else 0.5) for k in range(0, 360, 6)]
    found = openings(views, need=0.8)
    assert {round(math.degrees(o.heading)) for o in found} == set(range(0, 61, 6))
    mid = max(found, key=lambda o: o.margin)
    assert round(math.degrees(mid.heading)) == 30 and mid.depth == 8.0
    with pytest.raises(ValueError, match="NaN"):
        openings([(0.0, math.nan)], need=0.8)


# -- the leg choice ----------------------------------------------------------------------------
def test_leg_goes_through_the_doorway_into_unseen_space_and_past_the_wall():
    m = CoverageMemory()
    views = room_profile(walls=2.0, door_at=math.radians(90))
    for h, d in views:
        m.look(0.0, 0.0, h, d)
    leg = choose_leg(views, Pose2D(), m, need=0.8, stop_dist=0.3, roam_dist=2.0)
    assert leg.doorway and abs(wrap_angle(leg.heading - math.radians(90))) < math.radians(4)
    assert leg.length == pytest.approx(3.0), "through the wall 2 m away and 1 m beyond"
    assert not leg.fruitless


def test_leg_prefers_unseen_floor_and_not_going_back():
    views = [(math.radians(k), 6.0) for k in range(0, 360, 6)]
    m = CoverageMemory()
    for h, d in views:
        if math.cos(h) > -0.5:                  # everything but the -x side has been looked over
            m.look(0.0, 0.0, h, 6.0)
            m.look(3.0 * math.cos(h), 3.0 * math.sin(h), h, 6.0)
    leg = choose_leg(views, Pose2D(), m, need=0.8, stop_dist=0.3, roam_dist=2.0)
    assert math.cos(leg.heading) < -0.5, "towards the unseen side"
    fresh = CoverageMemory()
    back = choose_leg(views, Pose2D(), fresh, need=0.8, stop_dist=0.3, roam_dist=2.0, came_from=math.pi)
    assert abs(wrap_angle(back.heading - math.pi)) >= math.radians(60), "all else equal, not back"
    assert choose_leg([(h, 0.6) for h, _ in views], Pose2D(), m, 0.8, 0.3, 2.0) is None


def test_a_leg_with_nothing_unseen_is_fruitless():
    m = CoverageMemory()
    for i in range(-8, 9):
        for j in range(-8, 9):
            m.seen.add((i, j))
    leg = choose_leg(room_profile(walls=2.0), Pose2D(), m, need=0.8, stop_dist=0.3, roam_dist=2.0)
    assert leg.fruitless and "0 unseen cells" in leg.describe()


# -- the controller: scanning and roaming ----------------------------------------------------
def test_vision_scans_a_full_turn_then_fails_with_no_roaming():
    v = VisionNavigator(cfg(vision_scan_rate=0.5, vision_roam_legs=0))
    theta = 0.0
    for i in range(100):
        cmd = v.update(i * 0.1, Pose2D(0, 0, wrap_angle(theta)), None)
        if cmd.kind != "drive":
            break
        assert cmd.linear == 0.0 and cmd.angular == 0.5
        theta += 0.065
    assert cmd.kind == "failed" and cmd.cause is Cause.NOT_FOUND and "full turn" in cmd.reason
    assert 96 <= i <= 98


def test_vision_roams_along_the_open_heading_and_not_back():
    """A corridor open only towards +y (heading pi/2): legs of vision_roam_dist along it, on and on."""
    v = VisionNavigator(cfg(vision_scan_rate=0.5, vision_roam_legs=2, vision_roam_dist=2.0,
                            reactive_stop_dist=0.4, max_turn_rate=1.0, cruise_speed=0.3))
    pose, t, dt = Pose2D(), 0.0, 0.1
    open_at = lambda p: 6.0 if abs(wrap_angle(p.theta - math.pi / 2)) < 0.3 else 1.0
    leg_ends, state = [], v.state
    while len(leg_ends) < 3 and t < 300:
        cmd = v.update(t, pose, None, clearance=open_at(pose) if v.state != "roaming" else 6.0)
        if state == "roaming" and v.state == "scanning":
            leg_ends.append(pose)
        state = v.state
        assert cmd.kind not in ("failed", "reached"), cmd.reason
        if v.state == "roaming" and cmd.linear > 0:
            assert cmd.linear == pytest.approx(0.3), "roams at cruise speed on an open corridor"
        pose, t = kinematic(pose, cmd, dt), t + dt
    first, second, third = leg_ends
    assert 1.9 < math.hypot(first.x, first.y) < 2.2 and first.y > 1.7, "2 m along the open heading"
    assert second.y > first.y + 1.5 and third.y > second.y + 1.5, "never back the way it came"
    assert v.fruitless == 0


def test_vision_gives_up_when_legs_in_a_row_find_nothing_unseen():
    v = VisionNavigator(cfg(vision_scan_rate=0.5, vision_roam_legs=2, vision_roam_dist=1.0))
    for i in range(-20, 21):
        for j in range(-20, 21):
            v.memory.seen.add((i, j))            # everywhere already looked over
    pose, t, legs_seen = Pose2D(), 0.0, set()
    for _ in range(5000):
        cmd = v.update(t, pose, None, clearance=3.0)
        legs_seen.add(v.legs)
        if cmd.kind == "failed":
            break
        pose, t = kinematic(pose, cmd, 0.1), t + 0.1
    assert cmd.cause is Cause.NOT_FOUND and "nowhere unseen" in cmd.reason and "from 3 spots" in cmd.reason
    assert v.legs == 2 and v.fruitless == 3


def test_vision_fails_at_once_with_nowhere_open_to_roam():
    v = VisionNavigator(cfg(vision_scan_rate=0.5, vision_roam_legs=3, vision_roam_dist=2.0))
    pose, t = Pose2D(), 0.0
    for _ in range(200):
        cmd = v.update(t, pose, None, clearance=0.6)
        if cmd.kind == "failed":
            break
        pose, t = kinematic(pose, cmd, 0.1), t + 0.1
    assert cmd.kind == "failed" and "no open direction" in cmd.reason and v.legs == 0


def test_roaming_stops_for_obstacles_and_for_no_headway_and_a_sighting_starts_the_approach():
    v = VisionNavigator(cfg(vision_scan_rate=0.5, vision_roam_legs=3, vision_roam_dist=2.0,
                            reactive_stop_dist=0.4))
    pose, t = Pose2D(), 0.0
    while v.state == "scanning":
        cmd = v.update(t, pose, None, clearance=5.0)
        pose, t = kinematic(pose, cmd, 0.1), t + 0.1
    for _ in range(100):
        cmd = v.update(t, pose, None, clearance=5.0)
        if cmd.linear > 0:
            break
        pose, t = kinematic(pose, cmd, 0.1), t + 0.1
    assert cmd.linear > 0 and v.state == "roaming"
    cmd = v.update(t + 0.1, pose, None, clearance=0.3)
    assert cmd.linear == 0.0 and v.state == "scanning" and "obstacle" in cmd.reason
    # the next leg: commanded forward but not moving (a bump the depth did not see)
    t += 0.2
    while v.state == "scanning":
        cmd = v.update(t, pose, None, clearance=5.0)
        pose, t = kinematic(pose, cmd, 0.1), t + 0.1
    for _ in range(200):
        cmd = v.update(t, pose, None, clearance=5.0)
        if v.state != "roaming":
            break
        if cmd.linear == 0.0:
            pose = kinematic(pose, cmd, 0.1)
        t += 0.1
    assert v.state == "scanning" and "no headway" in cmd.reason
    cmd = v.update(t + 0.1, pose, seen(t + 0.1, rng=2.0))
    assert v.state == "driving" and cmd.linear > 0


# -- the controller: the approach ---------------------------------------------------------------
def test_vision_drives_centred_slows_and_stops_at_standoff():
    v = VisionNavigator(cfg(vision_speed=0.12, vision_slow_dist=1.0, standoff=0.35, heading_gain=1.5))
    cmd = v.update(0.0, Pose2D(), seen(0.0, offset=20.0, rng=3.0))
    assert v.state == "driving" and cmd.linear == pytest.approx(0.12)
    assert cmd.angular == pytest.approx(-1.5 * math.atan2(20.0, FX)), "steers towards the target"
    assert v.update(0.1, Pose2D(), seen(0.1, rng=0.85)).linear == pytest.approx(0.06)
    assert v.update(0.2, Pose2D(), seen(0.2, rng=0.36)).linear == pytest.approx(0.03), "floor speed"
    cmd = v.update(0.3, Pose2D(), seen(0.3, rng=0.35))
    assert cmd.kind == "reached" and v.state == "reached"


def test_vision_recentres_with_60_40_hysteresis():
    v = VisionNavigator(cfg(drift_stop_px=60, drift_resume_px=40))
    assert v.update(0.0, Pose2D(), seen(0.0, offset=60.0, rng=2.0)).linear > 0
    assert v.update(0.1, Pose2D(), seen(0.1, offset=61.0, rng=2.0)).linear == 0.0
    assert v.update(0.2, Pose2D(), seen(0.2, offset=41.0, rng=2.0)).linear == 0.0
    assert v.update(0.3, Pose2D(), seen(0.3, offset=40.0, rng=2.0)).linear > 0


def test_between_sightings_it_steers_by_the_estimate_not_the_last_turn():
    v = VisionNavigator(cfg(heading_gain=1.5))
    v.update(0.0, Pose2D(), seen(0.0, offset=30.0, world=(2.0, 0.0), rng=2.0))
    cmd = v.update(0.2, Pose2D(0.0, 0.0, -0.05), None)     # turned a little right since
    assert cmd.linear > 0 and cmd.angular == pytest.approx(1.5 * 0.05), "back towards (2, 0)"


def test_reactive_stop_ignores_the_target_and_what_is_past_the_standoff():
    c = cfg(reactive_stop_dist=0.4, standoff=0.35, vision_blocked_timeout=5.0)
    v = VisionNavigator(c)
    assert v.update(0.0, Pose2D(), seen(0.0, rng=0.45), clearance=0.38).kind == "drive", \
        "the obstacle at the target's range is the target"
    assert v.update(0.1, Pose2D(), seen(0.1, rng=0.6), clearance=0.3).kind == "drive", \
        "the table edge 0.3 m off, past the standoff point 0.25 m off, is not in the way"
    cmd = v.update(0.2, Pose2D(), seen(0.2, rng=2.0), clearance=0.39)
    assert cmd.kind == "stop" and v.state == "blocked"
    assert v.update(1.0, Pose2D(), seen(1.0, rng=2.0), clearance=1.0).kind == "drive" and v.state == "driving"


def test_blocked_without_an_estimate_gives_up_at_the_timeout():
    v = VisionNavigator(cfg(reactive_stop_dist=0.4, vision_blocked_timeout=5.0))
    cmd = v.update(0.1, Pose2D(), seen(0.1, world=None, rng=2.0), clearance=0.39)
    assert cmd.kind == "stop" and v.state == "blocked"
    assert v.update(5.0, Pose2D(), seen(5.0, world=None, rng=2.0), clearance=0.39).kind == "stop"
    cmd = v.update(5.1, Pose2D(), seen(5.1, world=None, rng=2.0), clearance=0.39)
    assert cmd.kind == "failed" and cmd.cause is Cause.BLOCKED


def test_blocked_goes_round_on_the_first_open_side_then_gives_up_when_nothing_is():
    v = VisionNavigator(cfg(reactive_stop_dist=0.4, vision_blocked_timeout=5.0, max_turn_rate=1.0))
    pose, t = Pose2D(), 0.0
    # the line to the target (3, 0) is blocked; 40 deg left is too, 40 deg right is open
    clear = lambda p: 2.0 if abs(wrap_angle(p.theta + math.radians(40))) < 0.2 else 0.39
    for _ in range(400):
        cmd = v.update(t, pose, seen(t, world=(3.0, 0.0), rng=math.hypot(3 - pose.x, pose.y)),
                       clearance=clear(pose))
        if "round the obstacle; approaching" in cmd.reason:
            break
        pose, t = kinematic(pose, cmd, 0.1), t + 0.1
    assert v.state == "driving" and v.detours == 1
    assert pose.y < -0.3 and math.hypot(pose.x, pose.y) == pytest.approx(0.6, abs=0.05), "0.6 m to the right"
    for _ in range(3000):                      # now nothing is open: detours run out, then it fails
        cmd = v.update(t, pose, seen(t, world=(3.0, 0.0), rng=2.5), clearance=0.39)
        if cmd.kind == "failed":
            break
        pose, t = kinematic(pose, cmd, 0.1), t + 0.1
    assert cmd.cause is Cause.BLOCKED and v.detours == MAX_DETOURS


def test_a_detour_heading_that_closes_as_soon_as_it_starts_tries_the_next_without_using_a_detour():
    """A probe heading looked open in a frame taken on the turn but is not (the bench's "went 0.0 m
    round the obstacle", twice in one search): the next heading is tried within the same detour."""
    v = VisionNavigator(cfg(reactive_stop_dist=0.4, vision_blocked_timeout=5.0, max_turn_rate=1.0))
    pose, t = Pose2D(), 0.0
    left, right = math.radians(40), math.radians(-40)
    opened = []                       # 40 deg left reads open once, then blocked; right is open
    def clear(p):
        if abs(wrap_angle(p.theta - left)) <= ROAM_ALIGNED and not opened:   # the aligned frame
            opened.append(t)
            return 2.0
        return 2.0 if abs(wrap_angle(p.theta - right)) < 0.2 else 0.39
    reasons = []
    for _ in range(400):
        cmd = v.update(t, pose, seen(t, world=(3.0, 0.0), rng=math.hypot(3 - pose.x, pose.y)),
                       clearance=clear(pose))
        reasons.append(cmd.reason)
        if "round the obstacle; approaching" in cmd.reason:
            break
        pose, t = kinematic(pose, cmd, 0.1), t + 0.1
    assert opened and any("after all" in r for r in reasons), "the false start was noticed"
    assert v.state == "driving" and v.detours == 1, "and cost no detour"
    assert pose.y < -0.3 and math.hypot(pose.x, pose.y) == pytest.approx(0.6, abs=0.05), "went right"


def test_the_next_detour_tries_the_side_the_last_one_took_first():
    """Going round a table takes several detours one way; alternating sides would undo them."""
    v = VisionNavigator(cfg(reactive_stop_dist=0.4, vision_blocked_timeout=5.0, max_turn_rate=1.0))
    pose, t = Pose2D(), 0.0
    clear = lambda p: 2.0 if abs(wrap_angle(p.theta + math.radians(40))) < 0.2 else 0.39   # right open
    for _ in range(400):
        cmd = v.update(t, pose, seen(t, world=(3.0, 0.0), rng=math.hypot(3 - pose.x, pose.y)),
                       clearance=clear(pose))
        if "round the obstacle; approaching" in cmd.reason:
            break
        pose, t = kinematic(pose, cmd, 0.1), t + 0.1
    assert v.detours == 1 and pose.y < -0.3
    pose = Pose2D(pose.x, pose.y, math.atan2(-pose.y, 3.0 - pose.x))    # facing the target again
    for _ in range(50):
        cmd = v.update(t, pose, seen(t, world=(3.0, 0.0), rng=2.5), clearance=0.39)
        t += 0.1
        if v.state == "detour" and cmd.angular != 0.0:
            break
    assert v.detours == 2 and cmd.angular < 0.0, "turns right first this time too"


def test_a_detour_that_gets_nowhere_ends_after_its_time():
    v = VisionNavigator(cfg(reactive_stop_dist=0.4, vision_blocked_timeout=60.0))
    t = 0.0
    while v.state != "detour" and t < 5.0:
        v.update(t, Pose2D(), seen(t, world=(3.0, 0.0), rng=3.0), clearance=0.39)
        t += 0.1
    assert v.state == "detour"
    while v.state == "detour" and t < 60.0:
        cmd = v.update(t, Pose2D(), None, clearance=5.0)     # wedged: it never turns
        t += 0.1
    assert v.state == "driving" and "no way round found" in cmd.reason
    assert t == pytest.approx(1.0 + DETOUR_TIME, abs=0.5)


def test_driving_that_gets_no_nearer_goes_round():
    """Commanded on but no nearer (pushing a table edge the reactive check misses): a detour."""
    v = VisionNavigator(cfg(reactive_stop_dist=0.4))
    t, cmd = 0.0, None
    while t < DRIVE_STALL_S + 5.0 and v.state == "driving" or t == 0.0:
        cmd = v.update(t, Pose2D(), seen(t, world=(2.0, 0.0), rng=2.0), clearance=5.0)
        t += 0.2
    assert v.state == "detour" and "no nearer than 2.00 m" in cmd.reason and v.detours == 1
    assert t == pytest.approx(DRIVE_STALL_S, abs=0.5)
    v = VisionNavigator(cfg(reactive_stop_dist=0.4))
    for k in range(200):                                   # closing in steadily: no detour
        cmd = v.update(k * 0.2, Pose2D(), seen(k * 0.2, world=(3.0, 0.0), rng=3.0 - 0.012 * k), clearance=5.0)
    assert v.state == "driving" and v.detours == 0


def test_lost_far_scans_again_lost_near_closes_in_on_the_estimate():
    v = VisionNavigator(cfg(target_lost_timeout=3.0))
    v.update(0.0, Pose2D(), seen(0.0, rng=2.0))
    assert v.update(3.0, Pose2D(), None).linear > 0
    cmd = v.update(3.01, Pose2D(), None)
    assert v.state == "scanning" and cmd.angular > 0 and cmd.linear == 0.0

    v = VisionNavigator(cfg(target_lost_timeout=3.0, standoff=0.32))
    near = CLOSE_RANGE - 0.2
    v.update(0.0, Pose2D(), seen(0.0, world=(near, 0.0), rng=near))
    pose, t = Pose2D(), 3.1
    for _ in range(1000):
        cmd = v.update(t, pose, None, clearance=near - pose.x)   # the target's table, but no box
        if cmd.kind != "drive":
            break
        assert v.state == "closing"
        pose, t = kinematic(pose, cmd, 0.2), t + 0.2
    assert cmd.kind == "reached" and "last estimate" in cmd.reason
    assert near - pose.x == pytest.approx(0.32, abs=0.02)


def test_closing_in_that_stops_gaining_ground_goes_round_then_scans_again():
    def stuck(v):
        v.update(0.0, Pose2D(), seen(0.0, world=(1.0, 0.0), rng=1.0))
        t = 3.1
        while t < 20.0 and v.state in ("driving", "closing"):
            cmd = v.update(t, Pose2D(), None)     # the robot does not move: the table is in the way
            t += 0.2
        return cmd
    v = VisionNavigator(cfg(target_lost_timeout=3.0))
    cmd = stuck(v)
    assert v.state == "detour" and "going round" in cmd.reason and v.detours == 1
    cmd = v.update(30.0, Pose2D(), None, clearance=5.0)
    assert cmd.angular > 0 and cmd.linear == 0.0, "turns 90 deg left of the line to the target first"
    v = VisionNavigator(cfg(target_lost_timeout=3.0))
    v.detours = MAX_DETOURS
    cmd = stuck(v)
    assert v.state == "scanning" and "cannot close in" in cmd.reason


# -- a tiny two-room world ------------------------------------------------------------------------
WALLS = [((0, 0), (8, 0)), ((8, 0), (8, 4)), ((8, 4), (0, 4)), ((0, 4), (0, 0)),
         ((4, 0), (4, 1.5)), ((4, 2.4), (4, 4))]          # a dividing wall with a 0.9 m door at y 1.5..2.4


def _hit(ox, oy, dx, dy, a, b):
    """Distance along the ray (o, d) to segment ab, or inf."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    den = dx * ey - dy * ex
    if abs(den) < 1e-12:
        return math.inf
    t = ((a[0] - ox) * ey - (a[1] - oy) * ex) / den
    u = ((a[0] - ox) * dy - (a[1] - oy) * dx) / den
    return t if t >= 0.0 and 0.0 <= u <= 1.0 else math.inf


def corridor(pose, half=0.22):
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    best = math.inf
    for k in range(-4, 5):
        ox, oy = pose.x - s * half * k / 4, pose.y + c * half * k / 4
        best = min(best, min(_hit(ox, oy, c, s, a, b) for a, b in WALLS))
    return best


def sighting_of(target, pose, t, half_fov=math.radians(34.5), see=3.5):
    dx, dy = target[0] - pose.x, target[1] - pose.y
    rng = math.hypot(dx, dy)
    bearing = wrap_angle(math.atan2(dy, dx) - pose.theta)
    if rng > see or abs(bearing) > half_fov:
        return None
    if min(_hit(pose.x, pose.y, dx / rng, dy / rng, a, b) for a, b in WALLS) < rng:
        return None
    return Sighting(t, CX - FX * math.tan(bearing), CX, FX, target, rng)


@pytest.mark.parametrize("start", [Pose2D(1.0, 3.0, 0.0), Pose2D(1.5, 0.8, 2.0)])
def test_the_search_finds_a_target_in_the_other_room_through_the_door(start):
    target = (6.5, 1.0)
    v = VisionNavigator(cfg(vision_scan_rate=0.5, reactive_stop_dist=0.3, vision_roam_dist=2.0,
                            standoff=0.32, cruise_speed=0.3))
    pose, t, dt = start, 0.0, 0.2
    for _ in range(int(600 / dt)):
        cmd = v.update(t, pose, sighting_of(target, pose, t), corridor(pose))
        if cmd.kind in ("reached", "failed"):
            break
        pose, t = kinematic(pose, cmd, dt), t + dt
        assert 0.0 < pose.x < 8.0 and 0.0 < pose.y < 4.0 and not (3.8 < pose.x < 4.2 and not 1.5 < pose.y < 2.4), \
            f"drove through a wall at {pose}"
    assert cmd.kind == "reached", f"{cmd.reason} after {t:.0f} s at {pose}"
    assert math.hypot(target[0] - pose.x, target[1] - pose.y) <= 0.35
    assert t < 400, f"took {t:.0f} s of the 600 s budget"


def test_a_glimpse_that_leads_nowhere_does_not_restart_the_scan():
    """Glimpsed at the same heading every turn and lost again: the scan carries on from where it
    was, so the full turn completes and the robot roams, instead of turning on the spot for good."""
    v = VisionNavigator(cfg(vision_scan_rate=0.5, target_lost_timeout=1.0, vision_roam_legs=3))
    pose, t, glimpses = Pose2D(), 0.0, 0
    for _ in range(2000):
        glimpse = None
        if v.state == "scanning" and abs(wrap_angle(pose.theta - 2.0)) < 0.06:
            glimpse, glimpses = seen(t, offset=-100.0, world=(-2.0, 4.0), rng=4.5), glimpses + 1
        cmd = v.update(t, pose, glimpse, clearance=3.0)
        if v.state == "roaming":
            break
        pose, t = kinematic(pose, cmd, 0.2), t + 0.2
    assert v.state == "roaming" and glimpses >= 1 and t < 60.0
