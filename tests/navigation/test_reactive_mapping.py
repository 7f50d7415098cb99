"""What a reactive stop stopped at goes on the map, and an approach that keeps stopping gives up."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fetchd.drivers.types import Pose2D
from fetchd.navigation.job import Job
from fetchd.navigation.mapped import APPROACH_STOP_PROGRESS, APPROACH_STOP_TIME, MAX_TRAVEL_STOPS
from fetchd.navigation.reactive import NEAR_BAND, Clearance, forward_clearance
from fetchd.testing.synthetic import Box, Scene

from nav_helpers import cfg, frame, stub_navigator


def test_the_clearance_holds_the_points_it_stopped_at():
    c = cfg(footprint_margin=0.075, reactive_corridor_margin=0.05, reactive_stop_dist=0.4)
    near = forward_clearance(frame(Scene([Box(0.35, 0.5, -0.1, 0.1, 0.0, 0.5)])), c)
    assert near.near.shape[0] == 2 and near.near.shape[1] > 0
    xs, ys = near.near
    assert xs.min() == pytest.approx(near.distance) and xs.max() <= near.distance + NEAR_BAND + 1e-9
    assert np.all(np.abs(ys) <= 0.1 + 1e-6), "the box's face, not anything beside the corridor"


def test_mark_obstacles_holds_points_as_certain_obstacles_that_rays_can_still_clear(tmp_path):
    nav, _, _ = stub_navigator(tmp_path, grid_size=100)
    g = nav.grid
    g.log_odds[:] = -3.0
    added = g.mark_obstacles(np.array([0.32, 0.33, 0.32]), np.array([0.02, 0.02, 0.07]))
    r, c = g.world_to_cell(0.32, 0.02)
    assert added == 2 and g.occupied()[r, c] and g.certain[r, c]
    assert g.mark_obstacles(np.array([0.33]), np.array([0.03])) == 0, "already held"
    assert g.mark_obstacles(np.array([99.0]), np.array([0.0])) == 0, "off the grid: ignored"
    for _ in range(11):                     # a thing that moved: rays through the cell clear it
        g.log_odds[r, c] += g.cfg.log_odds_miss
    assert not g.occupied()[r, c]


def test_a_reactive_stop_puts_what_stopped_it_on_the_map_and_the_replan_goes_round(tmp_path):
    """Random world 13, knobs on: something 0.28 m ahead (nearer the camera than ray_min, so never
    in the grid) stopped every plan straight into it, and the map showed an obstacle behind, so
    the robot could not back up to bring it into range. It planned and stopped every 0.3 s until
    the job timed out. Now the stop maps it, and the next plan goes round."""
    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    g = nav.grid
    g.log_odds[:] = -3.0                                  # an open room, mapped free
    goal = (2.0, 0.0)
    pose = Pose2D(0.0, 0.0, 0.0)
    robot.odometry.pose = pose
    job = Job("goto", "mapped", goal=goal, phase="plan")
    nav._job = job
    nav._travel(job, pose, 0.0, 5.0, goal, reach=0.3)
    assert all(abs(y) < 0.05 for _, y in nav.path), "straight ahead, through the unmapped thing"
    # the thing: a 0.3 m wide face 0.28 m ahead of the base origin
    ys = np.linspace(-0.15, 0.15, 13)
    nav._ahead = Clearance(0.28, True, ys.size, np.stack((np.full(ys.size, 0.28), ys)))
    nav._frame_pose = pose
    cmd = nav._travel(job, pose, 0.1, 0.28, goal, reach=0.3)
    assert cmd.kind == "replan" and "reactive stop" in cmd.reason
    r, c = g.world_to_cell(0.28, 0.0)
    assert g.occupied()[r, c], "what stopped the robot is on the map"
    nav._travel(job, pose, 2.2, 5.0, goal, reach=0.3)
    assert job.phase == "follow" and nav.path
    # the new way passes the thing at the robot's clearance, not through it
    far = nav.cfg.robot_radius
    for (ax, ay), (bx, by) in zip(nav.path, nav.path[1:]):
        for t in np.linspace(0.0, 1.0, 50):
            x, y = ax + t * (bx - ax), ay + t * (by - ay)
            if x > 0.2:
                assert min(math.hypot(x - 0.28, y - yy) for yy in ys) >= far - 0.05, (x, y)


def test_an_approach_that_keeps_stopping_without_getting_nearer_fails_unreachable(tmp_path):
    nav, _, _ = stub_navigator(tmp_path, grid_size=100)
    job = Job("approach", "mapped", target="banana", phase="approach")
    goal = (1.56, 0.0)
    still = Pose2D(0.0, 0.0, 0.0)
    assert not any(nav._approach_stopped(job, still, goal, 0.3 * k) for k in range(MAX_TRAVEL_STOPS + 5)), \
        "many stops in a few seconds: the map may yet show the way out"
    assert nav._approach_stopped(job, still, goal, APPROACH_STOP_TIME), "too many stops, for long enough"
    # getting nearer starts the count again
    job = Job("approach", "mapped", target="banana", phase="approach")
    for k in range(3 * MAX_TRAVEL_STOPS):
        nearer = Pose2D(k * (APPROACH_STOP_PROGRESS + 0.01), 0.0, 0.0)
        assert not nav._approach_stopped(job, nearer, (100.0, 0.0), 10.0 * k), k
    assert not nav._approach_stopped(job, still, None, 1000.0), "no goal: nothing to count against"


def test_an_approach_told_to_avoid_a_stand_spot_ends_on_another_side_of_the_table(tmp_path):
    """A grasp from where an approach stood found the banana out of reach (random worlds 8 and 17,
    from a side of the table where it lay deep): the next approach, given that stand spot, ends at least
    AVOID_RADIUS from it, at another side of the table; with every side avoided it still ends
    somewhere (the old way)."""
    from fetchd.navigation.approach_route import AVOID_RADIUS
    nav, _, _ = stub_navigator(tmp_path, grid_size=160)
    g = nav.grid
    g.log_odds[:] = -3.0
    r0, c0 = g.world_to_cell(-0.3, -0.25)
    r1, c1 = g.world_to_cell(0.3, 0.25)
    g.log_odds[r0:r1 + 1, c0:c1 + 1] = 3.0            # a 0.6 x 0.5 m table at the origin
    g.certain[r0:r1 + 1, c0:c1 + 1] = True
    banana, start = (0.0, 0.15), (0.0, -1.5)          # near the table's +y edge; the robot to its -y
    standoff = nav.cfg.standoff
    first = nav._approach_route(start, banana, standoff)
    assert first.ok
    end = first.waypoints[-1]
    assert end[1] > 0.25, f"without a hint it stands on the side nearest the banana: {end}"
    again = nav._approach_route(start, banana, standoff, None, (end,))
    assert again.ok
    other = again.waypoints[-1]
    assert math.hypot(other[0] - end[0], other[1] - end[1]) >= AVOID_RADIUS - 0.05, other
    everywhere = tuple((banana[0] + 0.7 * math.cos(a), banana[1] + 0.7 * math.sin(a))
                       for a in np.linspace(0.0, 2 * math.pi, 12, endpoint=False))
    assert nav._approach_route(start, banana, standoff, None, everywhere + (end, other)).ok


@pytest.mark.parametrize("avoid", [[("a", 1.0)], [(math.nan, 0.0)], [(1.0,)], [None]])
def test_approach_refuses_bad_avoid_spots_before_anything_moves(tmp_path, avoid):
    from fetchd.navigation.navigator import NavigationError
    nav, robot, _ = stub_navigator(tmp_path, grid_size=100)
    with pytest.raises(NavigationError, match="avoid"):
        nav.approach("banana", "mapped", avoid=avoid)
    assert nav._job is None, "refused: no job began"
    job = nav.approach("banana", "mapped", avoid=[(1.0, 2.0)])
    assert nav._job.avoid == ((1.0, 2.0),) and job["job"]["job"] == "approach"
