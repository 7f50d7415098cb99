"""Occupancy grid on analytic depth: walls appear, floor/ceiling/table-underside hits do not,
range limits, pose transforms, log-odds clamping and the two-viewpoint rule."""

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fetchd.drivers.types import Intrinsics, Pose2D
from fetchd.errors import ConfigError
from fetchd.navigation.grid import OccupancyGrid, disk_kernel
from fetchd.navigation.lines import bresenham, draw_segments
from fetchd.testing.synthetic import Box, Scene, camera_pose

from nav_helpers import cfg, frame, load_bench, wall_x


def occupied_xy(grid):
    r, c = np.nonzero(grid.occupied())
    return grid.cell_to_world(r, c)


def is_free(grid, x, y):
    return bool(grid.free()[grid.world_to_cell(x, y)])


def is_unknown(grid, x, y):
    return bool(grid.unknown()[grid.world_to_cell(x, y)])


def test_coordinates_centre_the_grid_on_the_start_pose():
    g = OccupancyGrid(cfg(), origin=Pose2D(1.0, -2.0, 0.7))
    assert g.world_to_cell(1.0, -2.0) == (150, 150)
    assert g.world_to_cell(1.0 - 7.5, -2.0 - 7.5) == (0, 0)
    assert g.cell_to_world(150, 150) == pytest.approx((1.025, -1.975))
    r, c = g.world_to_cell(np.array([1.0, 8.49]), np.array([-2.0, -2.0]))
    assert list(c) == [150, 299] and g.in_bounds(150, 299) and not g.in_bounds(150, 300)


def test_a_wall_at_two_metres_appears_and_the_space_before_it_is_free():
    g = OccupancyGrid(cfg())
    st_ = g.integrate(frame(Scene([wall_x(2.0)], ceiling=2.5)), Pose2D())
    x, y = occupied_xy(g)
    assert st_.cells_hit > 20 and x.size == st_.cells_hit
    assert np.all((x > 1.94) & (x < 2.06)), "the wall's front face lies at x = 2.0"
    assert y.min() < -1.0 and y.max() > 1.0, "the wall spans the field of view"
    for d in (0.5, 1.0, 1.5, 1.9):
        assert is_free(g, d, 0.0)
    assert is_unknown(g, 2.5, 0.0), "nothing is known behind the wall"
    assert g.certain_mask().sum() == 0, "one viewpoint certifies nothing"


def test_floor_and_ceiling_hits_are_not_obstacles():
    g = OccupancyGrid(cfg())
    down = camera_pose(0.55, -30.0)
    g.integrate(frame(Scene([], ceiling=None), cam=down), Pose2D())
    assert g.occupied().sum() == 0
    assert is_free(g, 1.0, 0.0), "a ray that reaches the floor clears up to the floor point"
    up = camera_pose(0.55, 30.0)
    g2 = OccupancyGrid(cfg())
    g2.integrate(frame(Scene([], ceiling=1.6), cam=up), Pose2D())
    assert g2.occupied().sum() == 0
    # an upward ray clears only while it is within the obstacle band (below 0.8 m); rays that
    # meet the ceiling within the scene's 10 m (optical depth) rise steeply enough to leave the
    # band within about 3 m (0.25 m / tan 6 deg = 2.4 m on the optical axis, more at the corners)
    r, c = np.nonzero(g2.free())
    x, y = g2.cell_to_world(r, c)
    assert x.size and np.hypot(x, y).max() < 3.2 and is_free(g2, 0.45, 0.0) and is_unknown(g2, 4.0, 0.0)


def test_table_undersides_and_low_objects_are_rejected_but_chair_height_counts():
    table = Box(1.5, 2.5, -0.5, 0.5, 0.85, 0.9)       # a table top above the 0.8 m band
    rug = Box(0.8, 1.2, -1.0, 1.0, 0.0, 0.05)         # 5 cm: below the band
    chair = Box(1.0, 1.3, 1.0, 1.3, 0.0, 0.45)
    g = OccupancyGrid(cfg())
    g.integrate(frame(Scene([table, rug], ceiling=2.5), cam=camera_pose(0.55, 10.0)), Pose2D())
    assert g.occupied().sum() == 0
    g.integrate(frame(Scene([chair], ceiling=2.5), pose=Pose2D(0, 0, math.pi / 4)), Pose2D(0, 0, math.pi / 4))
    x, y = occupied_xy(g)
    assert x.size > 0 and np.all((x > 0.95) & (x < 1.35) & (y > 0.95) & (y < 1.35))


def test_range_limits_far_returns_only_clear_and_near_returns_are_ignored():
    g = OccupancyGrid(cfg())
    g.integrate(frame(Scene([wall_x(6.0)], ceiling=None)), Pose2D())
    assert g.occupied().sum() == 0, "a return beyond ray_max (5 m) is no obstacle"
    r, c = np.nonzero(g.free())
    x, y = g.cell_to_world(r, c)
    dist = np.hypot(x, y)
    assert dist.max() > 4.5 and dist.max() <= 5.0 + 0.05, "it clears up to ray_max only"
    g2 = OccupancyGrid(cfg())
    g2.integrate(frame(Scene([wall_x(0.3)], ceiling=None)), Pose2D())
    assert g2.occupied().sum() == 0 and g2.free().sum() == 0, "returns nearer than ray_min change nothing"


def test_missing_depth_changes_nothing():
    f = frame(Scene([wall_x(2.0)]))
    f.depth[:] = np.nan
    g = OccupancyGrid(cfg())
    assert g.integrate(f, Pose2D()).rays == 0
    assert not g.occupied().any() and not g.free().any()


def test_frames_land_where_the_pose_at_capture_says():
    g = OccupancyGrid(cfg())
    pose = Pose2D(1.0, 1.0, math.pi / 2)      # facing +y; a wall across y = 3
    wall = Box(-5.0, 5.0, 3.0, 3.2, 0.0, 2.5)
    g.integrate(frame(Scene([wall]), pose=pose), pose)
    x, y = occupied_xy(g)
    assert np.all((y > 2.94) & (y < 3.06)) and abs(float(np.median(x)) - 1.0) < 0.2


def test_log_odds_clamp_lets_the_map_change_its_mind():
    c = cfg()
    g = OccupancyGrid(c)
    box = Box(2.0, 2.2, -0.3, 0.3, 0.0, 0.6)
    for _ in range(20):
        g.integrate(frame(Scene([box])), Pose2D())
    cell = g.world_to_cell(2.02, 0.0)
    assert g.log_odds[cell] == pytest.approx(c["log_odds_limit"])
    for _ in range(30):
        g.integrate(frame(Scene([])), Pose2D())   # the box was taken away: rays now pass through
    assert g.free()[cell]


def pillar_hits(g, pose):
    pillar = Box(2.0, 2.1, -0.05, 0.05, 0.0, 0.7)
    look = math.atan2(0.0 - pose.y, 2.05 - pose.x)
    p = Pose2D(pose.x, pose.y, look)
    intr = Intrinsics.from_fov(320, 240, 69.0)
    return g.integrate(frame(Scene([pillar]), pose=p, intr=intr), p)


@pytest.mark.parametrize("angle_deg,certified", [(10.0, False), (30.0, True)])
def test_two_viewpoint_rule_by_bearing(angle_deg, certified):
    g = OccupancyGrid(cfg(min_viewpoint_angle_deg=20.0, min_viewpoint_baseline=100.0))
    pillar_hits(g, Pose2D(0.0, 0.0))
    assert g.occupied().sum() > 0 and g.certain_mask().sum() == 0
    a = math.radians(180.0 - angle_deg)
    pillar_hits(g, Pose2D(2.05 + 2.05 * math.cos(a), 2.05 * math.sin(a)))
    assert bool(g.certain_mask().any()) is certified


@pytest.mark.parametrize("back,certified", [(0.3, False), (0.7, True)])
def test_two_viewpoint_rule_by_baseline(back, certified):
    g = OccupancyGrid(cfg(min_viewpoint_angle_deg=90.0, min_viewpoint_baseline=0.5))
    pillar_hits(g, Pose2D(0.0, 0.0))
    pillar_hits(g, Pose2D(-back, 0.0))          # same bearing, camera moved straight back
    assert bool(g.certain_mask().any()) is certified


def test_rotating_in_place_never_certifies():
    g = OccupancyGrid(cfg())
    scene = Scene([wall_x(2.0), Box(-2.2, -2.0, -5, 5, 0, 2.5)], ceiling=2.5)
    for i in range(12):
        pose = Pose2D(0.0, 0.0, 2 * math.pi * i / 12)
        g.integrate(frame(scene, pose=pose), pose)
    assert g.occupied().sum() > 40 and g.certain_mask().sum() == 0


def test_inflation_by_robot_radius():
    g = OccupancyGrid(cfg(footprint_margin=0.075))       # clearance radius 0.175 + 0.075 = 0.25 m
    g.log_odds[150, 150] = 4.0
    inf = g.inflated()
    assert inf[150, 155] and not inf[150, 156] and inf[146, 147] and not inf[146, 146]
    assert not g.inflated(certain_only=True).any()
    g.certain[150, 150] = True
    assert g.inflated(certain_only=True)[150, 155]


def test_matches_the_per_ray_reference_exactly():
    bench = load_bench("nav_grid")
    c = cfg(rays_per_frame=1200)
    intr = Intrinsics.from_fov(320, 240, 69.0)
    cam = camera_pose(0.55, -15.0, forward=0.1)
    g, ref = OccupancyGrid(c), bench.ReferenceGrid(c)
    for i, pose in enumerate([Pose2D(), Pose2D(0, 0, 1.6), Pose2D(0.5, -0.4, 3.0), Pose2D(1.0, 0.2, -1.2)]):
        f = frame(bench.room(), pose=pose, intr=intr, cam=cam, stamp=float(i))
        g.integrate(f, pose)
        ref.integrate(f, pose)
        assert np.array_equal(g.log_odds, ref.log_odds)
        assert np.array_equal(g.certain, ref.certain)
    assert g.occupied().sum() > 50 and g.certain_mask().sum() > 10


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 40), st.integers(0, 40), st.integers(0, 40), st.integers(0, 40))
def test_bresenham_replica_equals_opencv(r0, c0, r1, c1):
    m = np.zeros((41, 41), np.uint8)
    cv2.line(m, (c0, r0), (c1, r1), 1)
    bulk = np.zeros_like(m)
    draw_segments(bulk, np.array([r0]), np.array([c0]), np.array([r1]), np.array([c1]))
    ref = np.zeros_like(m)
    for r, c in bresenham(r0, c0, r1, c1):
        ref[r, c] = 1
    assert np.array_equal(m, ref) and np.array_equal(bulk, ref)


def test_the_grid_grows_to_hold_what_the_rays_reach_and_keeps_what_it_mapped():
    g = OccupancyGrid(cfg(grid_size=40, grid_grow_step=20, grid_max_size=400))   # 2 m a side
    behind = Pose2D(0.0, 0.0, math.pi)
    g.integrate(frame(Scene([Box(-0.9, -0.7, -5, 5, 0, 2.5)], ceiling=2.5), behind), behind)
    r, c = np.nonzero(g.log_odds)
    probe_x, probe_y = g.cell_to_world(r, c)
    keep = probe_x < -0.2                                # out of the second frame's view
    r, c, probe_x, probe_y = r[keep], c[keep], probe_x[keep], probe_y[keep]
    before = g.log_odds[r, c].copy()
    assert g.size == 40 and (before > 0).sum() > 10 and (before < 0).sum() > 100
    g.integrate(frame(Scene([wall_x(3.0)], ceiling=2.5)), Pose2D())
    assert g.size > 40 and g.size % 20 == 0 and g.log_odds.shape == (g.size, g.size)
    assert g.x0 == pytest.approx(-1.0), "nothing was needed on the left, so cell columns stay put there"
    assert np.array_equal(g.log_odds[g.world_to_cell(probe_x, probe_y)], before), "mapped cells keep their values"
    x, y = occupied_xy(g)
    front = x > 0
    assert np.all((x[front] > 2.94) & (x[front] < 3.06)), "the far wall is mapped where it stands"
    assert is_free(g, 2.5, 0.0)
    snap = g.snapshot()
    assert (snap.x0, snap.y0, snap.size) == (g.x0, g.y0, g.size)


def test_growth_stops_at_the_maximum_size():
    g = OccupancyGrid(cfg(grid_size=40, grid_grow_step=20, grid_max_size=70))
    g.integrate(frame(Scene([wall_x(3.0)], ceiling=2.5)), Pose2D())
    assert g.size == 70, "grows as far as allowed, not past it"
    x, _ = occupied_xy(g)
    assert x.size == 0 or x.max() < g.x0 + 70 * g.resolution, "hits beyond the edge are dropped"
    g.integrate(frame(Scene([wall_x(3.0)], ceiling=2.5)), Pose2D())
    assert g.size == 70


def test_swept_cells_follow_the_grid_when_it_grows():
    g = OccupancyGrid(cfg(grid_size=40, grid_grow_step=20, grid_max_size=400))
    g.mark_swept(0.0, 0.0)
    cell = g.world_to_cell(0.0, 0.0)
    assert g.swept[cell]
    g.integrate(frame(Scene([wall_x(3.0)], ceiling=2.5), Pose2D(0, 0, math.pi)), Pose2D(0, 0, math.pi))
    assert g.x0 < -1.0 and g.swept[g.world_to_cell(0.0, 0.0)] and g.swept.shape == g.log_odds.shape
    assert g.swept.sum() == disk_kernel(g.cfg.robot_radius / g.resolution).sum()


def test_bad_config_names_the_key():
    with pytest.raises(ConfigError, match="navigation.obstacle_min_z = 0.9 must be below"):
        cfg(obstacle_min_z=0.9)


def test_the_trail_keeps_a_doorway_the_robot_drove_through_open():
    from fetchd.navigation.route import traversable
    g = OccupancyGrid(cfg(grid_size=100))
    g.log_odds[:, :] = -2.0                              # all free
    g.log_odds[:, 60] = 2.0                               # a wall at col 60 ...
    g.log_odds[45:56, 60] = -2.0                          # ... with a 0.55 m doorway
    g.log_odds[47, 60] = g.log_odds[53, 60] = 2.0         # stray hits on the frame: shut once inflated
    y = g.cell_to_world(50, 0)[1]
    assert not traversable(g)[50, 60]
    for x in np.arange(-0.5, 1.0, 0.1):                  # the robot drove through it
        g.mark_swept(float(x), y)
    assert traversable(g)[50, 55:66].all(), "the trail through the door is open"
    g.log_odds[50, 62] = 2.0                              # something now stands on the trail
    assert not traversable(g)[50, 62]
    g.mark_swept(3.0, y)                                  # a jump (odometry reset): not joined
    assert not g.trail[50, 70:90].any()


def test_each_cell_remembers_the_nearest_view_and_keeps_it_when_the_grid_grows():
    """Floor seen from across the room is not floor looked at from near (a tag search needs near)."""
    g = OccupancyGrid(cfg(grid_size=160, grid_grow_step=20, grid_max_size=400))
    g.integrate(frame(Scene([wall_x(3.5)], ceiling=2.5)), Pose2D())
    near, far = g.world_to_cell(1.0, 0.0), g.world_to_cell(3.0, 0.0)
    assert 0.8 < g.nearest_view[near] < 1.2 and 2.8 < g.nearest_view[far] < 3.2
    assert g.seen_within(2.5)[near] and not g.seen_within(2.5)[far]
    assert np.isinf(g.nearest_view[g.world_to_cell(-2.0, 0.0)]), "never seen: no view"
    # the robot drives up and looks again: the far cell is now seen from near
    g.integrate(frame(Scene([wall_x(3.5)], ceiling=2.5), Pose2D(2.0, 0.0, 0.0)), Pose2D(2.0, 0.0, 0.0))
    assert g.seen_within(1.5)[g.world_to_cell(3.0, 0.0)]
    # a frame looking back past the grid's edge grows it; what was seen keeps its view
    before = float(g.nearest_view[g.world_to_cell(1.0, 0.0)])
    g.integrate(frame(Scene([wall_x(5.0)], ceiling=2.5), Pose2D(0, 0, math.pi)), Pose2D(0, 0, math.pi))
    assert g.nearest_view.shape == g.log_odds.shape and g.x0 < -4.0
    assert float(g.nearest_view[g.world_to_cell(1.0, 0.0)]) == pytest.approx(before)
