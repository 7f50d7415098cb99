"""Narrow gaps: a doorway the planner's full margin shuts but the robot fits is squeezed through
(down its middle), by exploration, by travel and home; a gap the robot does not fit stays shut.
Also: frontier reachability is the planner's (4-connected), so a corner-to-corner pinch is not
called reachable."""

from __future__ import annotations

import math

import cv2
import numpy as np

from fetchd.drivers.types import Pose2D
from fetchd.navigation.frontiers import find_frontiers
from fetchd.navigation.job import Job
from fetchd.navigation.route import plan_route, traversable
from fetchd.navigation.squeeze import SQUEEZE_COST, plan_squeeze, squeeze_traversable
from fetchd.testing.synthetic import Scene

from nav_helpers import cfg, frame, stub_navigator

# 8 m grid of 5 cm cells (origin at the centre); room A west of a wall at column 80 (x = 0),
# mapped free, room B east of it
WALL_COL = 80


def _room_and_a_gap(g, gap_cells: int, beyond: str = "free"):
    """Room A free; the wall at column 80 certain, with a gap of ``gap_cells`` free cells centred
    on row 80 (y = 0); room B mapped free (``beyond="free"``) or a strip of it seen through the gap
    with the rest unknown (``beyond="strip"``)."""
    g.log_odds[:] = 0.0
    g.log_odds[20:140, 20:WALL_COL] = -3.0
    for sl in ((19, slice(19, 141)), (140, slice(19, 141)), (slice(19, 141), 19), (slice(19, 141), 140)):
        g.log_odds[sl] = 3.0
        g.certain[sl] = True
    if beyond == "free":
        g.log_odds[20:140, WALL_COL + 1:140] = -3.0
    else:
        g.log_odds[70:91, WALL_COL + 1:WALL_COL + 40] = -3.0
    g.log_odds[20:140, WALL_COL] = 3.0
    g.certain[20:140, WALL_COL] = True
    lo = 80 - gap_cells // 2
    door = slice(lo, lo + gap_cells)
    g.log_odds[door, WALL_COL] = -3.0
    g.certain[door, WALL_COL] = False
    return door


def _along(waypoints, step=0.01):
    """Points every ``step`` metres along the legs between ``waypoints``."""
    out = []
    for (ax, ay), (bx, by) in zip(waypoints, waypoints[1:]):
        n = max(1, int(math.hypot(bx - ax, by - ay) / step))
        t = np.linspace(0.0, 1.0, n + 1)
        out.append(np.column_stack((ax + t * (bx - ax), ay + t * (by - ay))))
    return np.concatenate(out)


def _clearance(g, cells):
    d = cv2.distanceTransform((~g.occupied()).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return min(float(d[c]) for c in cells) * g.resolution


def test_a_gap_too_narrow_for_the_margin_is_squeezed_through_down_its_middle(tmp_path):
    nav, _, _ = stub_navigator(tmp_path, grid_size=160)
    g = nav.grid
    door = _room_and_a_gap(g, 9)        # 0.45 m of free cells: 0.5 m between the wall cells' centres
    start, goal = (-2.0, 1.0), (2.0, -1.0)
    assert not plan_route(g, start, goal).ok, "the full margin (0.25 m) shuts a 0.5 m gap"
    route = plan_squeeze(g, start, goal)
    assert route.ok and "squeez" in route.reason, route.reason
    # along every leg of the simplified path (what the follower steers along), the body fits,
    # and the gap is crossed down its middle, not along a jamb
    pts = _along(route.waypoints)
    r, c = g.world_to_cell(pts[:, 0], pts[:, 1])
    assert squeeze_traversable(g)[r, c].all()
    assert _clearance(g, list(zip(r, c))) > g.cfg.robot_radius, "the body always fits"
    at_wall = np.abs(pts[:, 0] - g.cell_to_world(0, WALL_COL)[0]) < 0.03
    assert at_wall.any() and np.all(np.abs(pts[at_wall, 1] - g.cell_to_world(80, 0)[1]) <= 0.05)
    # where the full margin is kept, a squeeze plan costs its length: the gap alone is priced
    g.log_odds[door, WALL_COL] = -3.0
    g.log_odds[60:100, WALL_COL] = -3.0
    g.certain[60:100, WALL_COL] = False
    open_route = plan_squeeze(g, start, goal)
    assert open_route.ok and abs(open_route.cost - plan_route(g, start, goal).cost) < 1e-6


def test_a_gap_the_robot_does_not_fit_stays_shut():
    from fetchd.navigation.grid import OccupancyGrid
    g = OccupancyGrid(cfg(grid_size=160))
    _room_and_a_gap(g, 7)               # 0.4 m between wall cell centres: the 0.4 m body does not fit
    assert not plan_squeeze(g, (-2.0, 0.0), (2.0, 0.0)).ok
    assert not squeeze_traversable(g)[80, WALL_COL]


def test_squeeze_costs_rise_towards_the_obstacle():
    from fetchd.navigation.grid import OccupancyGrid
    from fetchd.navigation.squeeze import squeeze_costs
    g = OccupancyGrid(cfg(grid_size=160))
    _room_and_a_gap(g, 9)
    normal = traversable(g)
    blocked, weights = squeeze_costs(g, normal)
    row = weights[80 - 30, WALL_COL - 10:WALL_COL]       # a row of room A that runs up to the wall
    open_row = ~blocked[80 - 30, WALL_COL - 10:WALL_COL]
    costs = row[open_row]
    assert costs[0] == 1.0 and np.all(np.diff(costs) >= 0.0) and 1.0 < costs[-1] <= SQUEEZE_COST
    assert not blocked[80 - 30, WALL_COL - 5] and blocked[80 - 30, WALL_COL - 4], "0.2 m kept"


def test_exploration_squeezes_through_when_no_frontier_is_reachable_with_the_margin(tmp_path):
    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    g = nav.grid
    _room_and_a_gap(g, 9, beyond="strip")
    robot.odometry.pose = pose = Pose2D(-2.0, 0.5, 0.0)
    nav.approach("cup", "mapped")
    job = nav._job
    job.phase = "explore"
    normal = traversable(g)
    report = find_frontiers(g.free() | g.swept, g.unknown() & ~g.swept, g.occupied(),
                            g.world_to_cell(pose.x, pose.y), nav.cfg, cell_to_world=g.cell_to_world,
                            traversable=normal)
    assert not report.frontiers, "every frontier beyond the gap is unreachable with the margin"
    cmd = nav._explore(job, pose, 0.0, 5.0, None)
    assert cmd.kind == "plan" and "squeezing" in cmd.reason, cmd.reason
    assert job.goal_is_fallback and job.goal_frontier[0] > 0.0, "a frontier in room B"
    crossings = [(a, b) for a, b in zip(nav.path, nav.path[1:]) if (a[0] > 0) != (b[0] > 0)]
    assert crossings and all(abs(a[1]) <= 0.25 and abs(b[1]) <= 0.25 for a, b in crossings)


def test_home_squeezes_back_through_the_gap_before_crossing_or_the_trail(tmp_path):
    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    g = nav.grid
    _room_and_a_gap(g, 9)
    robot.odometry.pose = pose = Pose2D(2.0, -1.0, 0.0)
    home = (-2.0, 0.0)
    job = Job("home", "mapped", goal=home, phase="plan")
    cmd = nav._travel(job, pose, 0.0, 5.0, home, reach=0.3)
    assert cmd.kind != "failed" and job.route == "squeeze", (cmd.reason, job.route)
    assert math.hypot(nav.path[-1][0] - home[0], nav.path[-1][1] - home[1]) <= 0.3


def test_frontier_reachability_is_the_planners_not_corner_to_corner():
    from fetchd.navigation.grid import OccupancyGrid
    g = OccupancyGrid(cfg(grid_size=60))
    g.log_odds[:] = 3.0
    g.log_odds[5:20, 5:20] = -3.0      # the robot's room
    g.log_odds[20:40, 20:35] = -3.0    # a room touching it only corner to corner at (19, 19)/(20, 20)
    g.log_odds[40, 20:35] = 0.0        # with unknown beyond it: a frontier
    trav = g.free()                     # no inflation: the corner pinch is all that joins them
    report = find_frontiers(g.free(), g.unknown(), g.occupied(), (10, 10), cfg(grid_size=60,
                            frontier_obstacle_clearance=0.0, frontier_min_robot_dist=0.0),
                            cell_to_world=g.cell_to_world, traversable=trav)
    assert not report.frontiers and any(r.reason == "unreachable" for r in report.rejected)


def test_a_doorway_seen_at_a_slant_with_stray_frame_hits_is_squeezed_through(tmp_path):
    """The issue's case: a 0.8 m doorway seen only at a slant from room A, with stray hits on its
    frame (an uncertain cell grown a little into the gap from each jamb); beyond it a room
    never seen. Before: no frontier is reachable with the margin. Now exploration sets out
    through the doorway."""
    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    g = nav.grid
    door = _room_and_a_gap(g, 16, beyond="strip")          # 0.8 m
    for r in (*range(door.start, door.start + 3), *range(door.stop - 3, door.stop)):   # 15 cm each side
        g.log_odds[r, WALL_COL] = 0.85
        g.certain[r, WALL_COL] = False
    robot.odometry.pose = pose = Pose2D(-1.5, 1.5, -0.8)
    normal = traversable(g)
    report = find_frontiers(g.free() | g.swept, g.unknown() & ~g.swept, g.occupied(),
                            g.world_to_cell(pose.x, pose.y), nav.cfg, cell_to_world=g.cell_to_world,
                            traversable=normal)
    assert not report.frontiers
    nav.approach("cup", "mapped")
    job = nav._job
    job.phase = "explore"
    cmd = nav._explore(job, pose, 0.0, 5.0, None)
    assert cmd.kind == "plan" and job.goal_frontier[0] > 0.0, cmd.reason
    # a look square-on through the gap then erases the stray hits: rays through it are integrated
    # as free (three frames take a single hit's 0.85 below the free threshold)
    fr = frame(Scene([]), Pose2D(-1.0, 0.0, 0.0))
    for _ in range(3):
        nav.grid.integrate(fr, Pose2D(-1.0, 0.0, 0.0))
    assert not g.occupied()[door, WALL_COL].any()
