"""Frontiers on a hand-built grid: clustering, each filter with its reason, ranking, sighting
preference, and the no-progress blacklist with injected time."""

import math
import pytest

from fetchd.navigation.frontiers import FrontierBlacklist, find_frontiers, frontier_cells
from fetchd.navigation.grid import OccupancyGrid

from nav_helpers import cfg

FREE, OCC = -1.0, 1.0


def corridor(**over):
    """100 x 100 cells of 5 cm; a corridor of free cells rows 40-60, cols 10-90, walls above and
    below, unknown beyond both ends: one frontier cluster at each end (col 10 and col 90)."""
    c = cfg(grid_size=100, **over)
    g = OccupancyGrid(c)
    g.log_odds[40:61, 10:91] = FREE
    g.log_odds[39, 9:92] = OCC
    g.log_odds[61, 9:92] = OCC
    return g, c


def run(g, c, robot=(50, 40), **kw):
    return find_frontiers(g.free(), g.unknown(), g.occupied(), robot, c, cell_to_world=g.cell_to_world, **kw)


def goals_cols(report):
    return [f.goal_cell[1] for f in report.frontiers]


def test_frontier_cells_are_free_cells_next_to_unknown():
    g, _ = corridor()
    cells = frontier_cells(g.free(), g.unknown())
    assert cells[40:61, 10].all() and cells[40:61, 90].all()
    assert not cells[40:61, 11:90].any(), "cells walled off from the unknown are no frontier"


def test_both_ends_found_and_ranked_by_unknown_area_over_distance():
    g, c = corridor()
    rep = run(g, c)
    assert goals_cols(rep) == [10, 90], "the nearer end first (same unknown area)"
    left, right = rep.frontiers
    assert left.size == right.size == 21
    assert left.distance == pytest.approx(1.5) and right.distance == pytest.approx(2.5)
    assert left.score == pytest.approx(left.unknown_area / 1.5)
    assert left.unknown_area > 1.0 and not rep.rejected


def test_small_clusters_are_discarded():
    g, c = corridor(min_frontier_cells=22)
    rep = run(g, c)
    assert not rep.frontiers and {r.reason for r in rep.rejected} == {"too_small"}
    g2, c2 = corridor(min_frontier_cells=21)
    assert len(run(g2, c2).frontiers) == 2


def test_clusters_near_the_robot_are_discarded():
    g, c = corridor(frontier_min_robot_dist=2.0)
    rep = run(g, c)
    assert goals_cols(rep) == [90]
    assert [(r.goal_cell[1], r.reason) for r in rep.rejected] == [(10, "too_close")]


def test_clusters_near_an_obstacle_are_discarded():
    g, c = corridor()
    g.log_odds[40:61, 96] = OCC              # 6 cells = 0.30 m beyond every cell of the right cluster
    rep = run(g, c)
    assert goals_cols(rep) == [10]
    assert rep.rejected_for("near_obstacle")[0].goal_cell == (50, 90)


def test_a_cluster_hugging_an_obstacle_takes_its_clear_cell_nearest_the_centroid():
    """A doorway seen at a slant: the middle of its frontier is near the door frame, but the
    cluster has cells clear of it, so it is not discarded; its goal moves to the nearest such."""
    g, c = corridor()
    g.log_odds[50, 96] = OCC                 # 0.30 m beyond the middle (50, 90) only
    rep = run(g, c)
    assert goals_cols(rep) == [10, 90]
    goal = [f for f in rep.frontiers if f.goal_cell[1] == 90][0].goal_cell
    assert goal != (50, 90) and math.hypot(goal[0] - 50, goal[1] - 96) * 0.05 >= c["frontier_obstacle_clearance"]
    g2, c2 = corridor()
    g2.log_odds[50, 98] = OCC                # 8 cells = 0.40 m: clear enough
    assert goals_cols(run(g2, c2)) == [10, 90]


def test_unreachable_clusters_are_discarded_and_reported():
    g, c = corridor()
    g.log_odds[40:61, 70] = OCC              # a wall across the corridor
    rep = run(g, c)
    assert goals_cols(rep) == [10]
    assert [r.goal_cell for r in rep.rejected_for("unreachable")] == [(50, 90)]
    assert rep.to_dict()["unreachable"][0]["x"] == pytest.approx(g.cell_to_world(50, 90)[0])
    g.log_odds[40:47, 70] = FREE             # a gap too narrow for the robot (inflated shut)
    assert goals_cols(run(g, c)) == [10]
    g.log_odds[40:55, 70] = FREE             # a doorway 0.7 m wide
    assert goals_cols(run(g, c)) == [10, 90]


def test_reachability_can_use_the_planners_own_mask():
    """A doorway the filter's robot_radius lets through but the planner's wider clearance does not:
    with the planner's mask, the frontier beyond is unreachable here too, not a plan that fails."""
    from fetchd.navigation.grid import inflate
    g, c = corridor()
    g.log_odds[40:61, 70] = OCC
    g.log_odds[45:56, 70] = FREE             # a gap of 11 cells (0.55 m): passable at 0.2 m radius
    assert goals_cols(run(g, c)) == [10, 90]
    planner = g.free() & ~inflate(g.occupied(), 6.5)   # 0.32 m
    rep = run(g, c, traversable=planner)
    assert goals_cols(rep) == [10] and [r.goal_cell for r in rep.rejected_for("unreachable")] == [(50, 90)]


def test_blacklisted_frontiers_are_discarded_and_reported():
    g, c = corridor()
    bl = FrontierBlacklist(c)
    bl.add(g.cell_to_world(50, 10), now=5.0, reason="planner failed")
    rep = run(g, c, blacklist=bl)
    assert goals_cols(rep) == [90]
    assert rep.rejected_for("blacklisted")[0].goal_cell == (50, 10)
    d = rep.to_dict()
    assert len(d["blacklisted"]) == 1 and d["rejected"]["blacklisted"] == 1


def test_frontiers_near_the_last_sighting_are_preferred():
    g, c = corridor()
    rep = run(g, c, sighting=g.cell_to_world(50, 95))
    assert goals_cols(rep) == [90, 10]
    assert rep.frontiers[0].near_sighting and not rep.frontiers[1].near_sighting
    far = run(g, c, sighting=g.cell_to_world(50, 50))     # 2 m from both: no preference
    assert goals_cols(far) == [10, 90]


def test_no_progress_blacklists_at_the_timeout():
    c = cfg(frontier_timeout=30.0, frontier_progress=0.25)
    bl = FrontierBlacklist(c)
    goal = (3.0, 0.0)
    bl.pursue(goal, now=0.0, distance=3.0)
    assert not bl.update(10.0, 2.9)            # 0.1 m nearer is not progress
    assert not bl.update(29.9, 2.9)
    assert bl.update(30.0, 2.9)
    assert bl.contains(goal) and bl.contains((3.4, 0.0)) and not bl.contains((3.6, 0.0))
    assert bl.to_list()[0]["reason"] == "no progress for 30 s"


def test_progress_restarts_the_timer():
    bl = FrontierBlacklist(cfg(frontier_timeout=30.0, frontier_progress=0.25))
    bl.pursue((3.0, 0.0), now=0.0, distance=3.0)
    assert not bl.update(20.0, 2.7)            # 0.3 m nearer: progress at t = 20
    assert not bl.update(49.9, 2.6)
    assert bl.update(50.0, 2.6)
    bl.pursue((0.0, 5.0), now=60.0, distance=5.0)
    bl.release()
    assert not bl.update(1000.0, 5.0), "a released pursuit never times out"


def test_frontiers_of_a_grid_from_a_pose():
    from fetchd.drivers.types import Pose2D
    from fetchd.navigation.frontiers import frontiers_of
    g, c = corridor()
    x, y = g.cell_to_world(50, 40)
    rep = frontiers_of(g, Pose2D(x, y, 0.0), c)
    assert goals_cols(rep) == [10, 90]


def test_a_tag_search_counts_floor_seen_only_from_afar_as_unsearched():
    """A closed room seen whole from one end has no frontier for an object search; for a tag
    search the floor seen only from beyond navigation.tag_search_range has one, at the edge of
    what was seen from near."""
    from types import SimpleNamespace
    from fetchd.drivers.types import Pose2D
    from fetchd.navigation.grid import OccupancyGrid
    from fetchd.navigation.job import Job
    from fetchd.navigation.mapped import MappedBehaviours
    from fetchd.targets import Target
    from fetchd.testing.synthetic import Box, Scene
    from nav_helpers import frame, wall_x

    c = cfg(tag_search_range=2.5)
    g = OccupancyGrid(c)
    room = Scene([wall_x(5.0), Box(-0.5, 5.0, 1.0, 1.2, 0.0, 2.5), Box(-0.5, 5.0, -1.2, -1.0, 0.0, 2.5),
                  Box(-0.7, -0.5, -1.2, 1.2, 0.0, 2.5)], ceiling=2.5)
    for k in range(16):                      # a full turn at the room's west end
        pose = Pose2D(0.3, 0.0, k * math.pi / 8)
        g.integrate(frame(room, pose), pose)
    nav = SimpleNamespace(grid=g, cfg=c)

    def frontiers(target):
        free, unknown = MappedBehaviours._search_masks(nav, Job("approach", "mapped", target=target))
        return find_frontiers(free, unknown, g.occupied(), g.world_to_cell(0.3, 0.0), c,
                              cell_to_world=g.cell_to_world).frontiers

    assert not [f for f in frontiers(Target.parse("banana")) if f.goal[0] > 1.0], \
        "an object search has seen the whole room"
    east = [f for f in frontiers(Target.parse("tag:0")) if f.goal[0] > 1.0]
    assert east, "a tag search has not looked at the room's east end from near"
    assert all(2.0 < f.goal[0] < 3.2 and abs(f.goal[1]) < 1.0 for f in east)


def test_the_frontier_in_hand_is_kept_unless_another_is_clearly_better():
    """Two frontiers whose scores cross as the robot drives between them were chosen by turns for
    300 s (random world 15); a re-choice keeps the goal in hand unless outscored 1.5 times."""
    from fetchd.navigation.frontiers import SWITCH_FACTOR, Frontier, prefer_current

    def f(x, score):
        return Frontier((0, 0), (x, 0.0), 10, 1.0, 1.0, score)

    a, b = f(1.0, 1.0), f(5.0, 1.4)
    ranked = prefer_current([b, a], current=(1.2, 0.1))
    assert ranked[0].goal == (1.2, 0.1) and ranked[1] is b, "kept, at the goal in hand itself"
    assert prefer_current([f(5.0, SWITCH_FACTOR + 0.1), a], current=(1.2, 0.1))[0].goal == (5.0, 0.0)
    assert prefer_current([b, a], current=(3.0, 3.0))[0] is b, "the goal in hand is no longer a frontier"
    assert prefer_current([b, a], current=None)[0] is b
    assert prefer_current([], current=(1.0, 0.0)) == []
