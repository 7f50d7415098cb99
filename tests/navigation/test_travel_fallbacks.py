"""Getting there when the map says no: across unknown space at a cost, and home by the trail."""

from __future__ import annotations

import math

import numpy as np

from fetchd.drivers.types import Pose2D
from fetchd.navigation.job import Job
from fetchd.navigation.route import plan_crossing, plan_route

from nav_helpers import stub_navigator

# a 8 m grid of 5 cm cells; two rooms either side of a wall at column 80 (x = 0) with a
# doorway at rows 74-86 (y = -0.3 .. +0.3)
WALL_COL, DOOR = 80, slice(74, 87)


def _two_rooms(nav, door="open"):
    g = nav.grid
    g.log_odds[:] = 0.0
    g.log_odds[20:140, 20:140] = -3.0                # both rooms mapped free, in outer walls
    for sl in ((slice(19, 141), 19), (slice(19, 141), 140), (19, slice(19, 141)), (140, slice(19, 141))):
        g.log_odds[sl] = 3.0
        g.certain[sl] = True
    g.log_odds[20:140, WALL_COL] = 3.0               # the wall between them ...
    g.certain[20:140, WALL_COL] = True
    if door == "open":
        g.log_odds[DOOR, WALL_COL] = -3.0            # ... with its doorway
        g.certain[DOOR, WALL_COL] = False
    elif door == "unknown":
        g.log_odds[DOOR, WALL_COL - 6:WALL_COL + 7] = 0.0   # the doorway never seen
        g.certain[DOOR, WALL_COL] = False
    # door == "closed": stray certain hits fill the doorway (a wall drawn twice across it)
    return g


def _drive_through(nav, robot, points):
    for x, y in points:
        robot.odometry.pose = Pose2D(x, y, 0.0)
        nav.localisation.record_path(robot.odometry.pose)


def test_a_goto_to_where_the_trail_passed_retraces_it_when_the_map_has_no_way(tmp_path):
    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    g = _two_rooms(nav, door="closed")
    _drive_through(nav, robot, [(-2.0 + 0.05 * i, 0.0) for i in range(81)] + [(2.0, 0.05 * i) for i in range(1, 21)])
    pose = robot.pose
    back = (-1.5, 0.1)                               # 0.1 m off the trail: the command's pose
    assert not plan_route(g, (pose.x, pose.y), back, reach=0.3).ok
    job = Job("goto", "mapped", goal=back, phase="plan")
    cmd = nav._travel(job, pose, 0.0, 5.0, back, reach=0.3)
    assert job.route == "trail" and cmd.kind != "failed", cmd.reason
    assert math.hypot(nav.path[-1][0] - back[0], nav.path[-1][1] - back[1]) < 1e-6
    off = Job("goto", "mapped", goal=(-2.0, 1.5), phase="plan")   # 1.5 m from anywhere it drove
    assert nav._travel(off, pose, 0.0, 5.0, (-2.0, 1.5), reach=0.3).kind == "failed"


def test_home_by_the_trail_when_the_doorway_is_closed(tmp_path):
    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    g = _two_rooms(nav, door="closed")
    home = (-2.0, 0.0)
    # out of room A through the doorway into room B, a loop there, then to (2, 1)
    path = ([(-2.0 + 0.05 * i, 0.0) for i in range(81)] + [(2.0, 0.05 * i) for i in range(1, 21)]
            + [(2.0 - 0.05 * i, 1.0) for i in range(1, 11)] + [(1.5, 1.0 - 0.05 * i) for i in range(1, 11)]
            + [(1.5 + 0.05 * i, 0.5 + 0.05 * i) for i in range(1, 11)])
    _drive_through(nav, robot, path)
    pose = robot.pose
    assert not plan_route(g, (pose.x, pose.y), home, reach=0.3).ok, "the map must have no way home"
    assert not plan_crossing(g, (pose.x, pose.y), home, reach=0.3).ok, "nor one across unknown space"
    job = Job("home", "mapped", goal=home, phase="plan")
    cmd = nav._travel(job, pose, 0.0, 5.0, home, reach=0.3)
    assert job.route == "trail" and cmd.kind != "failed", cmd.reason
    way = nav.path
    assert way[0] == (pose.x, pose.y) and math.hypot(way[-1][0] - home[0], way[-1][1] - home[1]) < 1e-6
    # it goes back through the doorway (x crosses 0 within the door's rows), not through the wall
    crossings = [(a, b) for a, b in zip(way, way[1:]) if (a[0] > 0) != (b[0] > 0)]
    assert crossings and all(abs(a[1]) < 0.3 and abs(b[1]) < 0.3 for a, b in crossings)


def test_home_takes_the_trail_after_reactive_stops_on_the_maps_way(tmp_path):
    """The map shows a way home (the doorway open), but something the grid does not hold keeps
    stopping the robot on it: after HOME_TRAIL_AFTER_STOPS stops the trip home drives the trail."""
    from fetchd.navigation.mapped import HOME_TRAIL_AFTER_STOPS
    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    g = _two_rooms(nav, door="open")
    home = (-2.0, 0.0)
    _drive_through(nav, robot, [(-2.0 + 0.05 * i, 0.0) for i in range(81)] + [(2.0, 0.05 * i) for i in range(1, 21)])
    pose = robot.pose
    assert plan_route(g, (pose.x, pose.y), home, reach=0.3).ok
    job = Job("home", "mapped", goal=home, phase="plan")
    job.reactive_stops = HOME_TRAIL_AFTER_STOPS - 1
    nav._travel(job, pose, 0.0, 5.0, home, reach=0.3)
    assert job.route == "map"
    job.phase, job.reactive_stops = "plan", HOME_TRAIL_AFTER_STOPS
    cmd = nav._travel(job, pose, 0.0, 5.0, home, reach=0.3)
    assert job.route == "trail" and cmd.kind != "failed", cmd.reason
    assert math.hypot(nav.path[-1][0] - home[0], nav.path[-1][1] - home[1]) < 1e-6
    # a goto to where the trail passed (the mission's trip back to where its command was given)
    # takes it as home does; a goto to a place the robot never drove through keeps to the map
    goto = Job("goto", "mapped", goal=home, phase="plan")
    goto.reactive_stops = HOME_TRAIL_AFTER_STOPS
    nav._travel(goto, pose, 0.0, 5.0, home, reach=0.3)
    assert goto.route == "trail"
    elsewhere = (-2.0, 1.5)
    goto = Job("goto", "mapped", goal=elsewhere, phase="plan")
    goto.reactive_stops = HOME_TRAIL_AFTER_STOPS
    nav._travel(goto, pose, 0.0, 5.0, elsewhere, reach=0.3)
    assert goto.route == "map"


def test_an_unseen_doorway_is_crossed_at_a_cost_and_open_space_is_preferred(tmp_path):
    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    g = _two_rooms(nav, door="unknown")
    start, goal = (-2.0, 0.0), (2.0, 0.0)
    assert not plan_route(g, start, goal).ok
    crossing = plan_crossing(g, start, goal)
    assert crossing.ok and "unknown" in crossing.reason
    assert crossing.cost > 4.0    # the unknown metres cost more than their length
    # with the doorway open, the crossing planner takes the known way and it costs its length
    g = _two_rooms(nav, door="open")
    known = plan_crossing(g, start, goal)
    assert known.ok and abs(known.cost - plan_route(g, start, goal).cost) < 1e-6


def test_goto_fails_unreachable_when_no_way_exists_and_home_has_no_trail(tmp_path):
    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    _two_rooms(nav, door="closed")
    robot.odometry.pose = Pose2D(2.0, 0.0, 0.0)
    for kind in ("goto", "home"):
        job = Job(kind, "mapped", goal=(-2.0, 0.0), phase="plan")
        cmd = nav._travel(job, robot.pose, 0.0, 5.0, (-2.0, 0.0), reach=0.3)
        assert cmd.kind == "failed" and cmd.cause.value == "unreachable", (kind, cmd)


def test_a_trip_from_inside_the_margin_first_backs_out_the_way_the_robot_came(tmp_path):
    """An approach ends inside the inflated margin of the table its target stands on; a home
    from there first backs straight out over the floor the robot swept coming in (at most
    MAX_BACKOUTS times), then plans; a robot with unswept floor behind it does not back."""
    from fetchd.navigation.mapped import BACKUP_SPEED, MAX_BACKOUTS
    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    g = nav.grid
    g.log_odds[20:140, 20:140] = -3.0
    g.log_odds[70:90, 90:110] = 3.0                     # a table east of the robot
    for i in range(30):                                 # the creep up to it, heading +x
        g.mark_swept(0.35 + 0.02 * i - 0.6, 0.0)
    pose = Pose2D(0.35 + 0.02 * 29 - 0.6, 0.0, 0.0)     # 0.15 m short of the table's west side
    robot.odometry.pose = pose
    home = (-2.0, 0.0)
    job = Job("home", "mapped", goal=home, phase="plan")
    for k in range(MAX_BACKOUTS):
        cmd = nav._travel(job, pose, 10.0 * k, 5.0, home, reach=0.3)
        assert cmd.kind == "drive" and cmd.linear == BACKUP_SPEED and cmd.angular == 0.0, cmd.reason
        assert job.recover_until > 10.0 * k and job.phase == "plan"
    cmd = nav._travel(job, pose, 100.0, 5.0, home, reach=0.3)
    assert "backing out" not in cmd.reason and job.phase == "follow", "then it plans"
    # unswept floor behind: no backing into the unknown
    g.swept[:] = False
    job = Job("home", "mapped", goal=home, phase="plan")
    cmd = nav._travel(job, pose, 0.0, 5.0, home, reach=0.3)
    assert "backing out" not in cmd.reason
