"""Exploration's last resorts before it declares the home explored: a look-out for a frontier
the robot's free space does not reach (seen at a slant through a doorway)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from fetchd.drivers.types import Pose2D
from fetchd.navigation.frontiers import FrontierBlacklist, find_frontiers
from fetchd.navigation.grid import OccupancyGrid
from fetchd.navigation.mapped import MappedBehaviours
from fetchd.navigation.route import traversable

from nav_helpers import cfg


def _room_and_a_view_beyond_the_wall():
    c = cfg(grid_size=160)
    g = OccupancyGrid(c)                     # 8 m a side, cells of 5 cm, origin at the centre
    g.log_odds[10:60, 10:50] = -2.0          # the room the robot has mapped
    g.log_odds[10:60, 50] = 2.0              # its east wall
    g.log_odds[30:36, 55:75] = -2.0          # a strip seen beyond it, cut off from the room
    return c, g


def _navigator(c, g, pose):
    report = find_frontiers(g.free(), g.unknown(), g.occupied(), g.world_to_cell(pose.x, pose.y), c,
                            cell_to_world=g.cell_to_world)
    return SimpleNamespace(grid=g, cfg=c, report=report, blacklist=FrontierBlacklist(c))


def test_an_unreachable_frontier_gets_a_look_out_in_reach_near_it():
    c, g = _room_and_a_view_beyond_the_wall()
    pose = Pose2D(*g.cell_to_world(35, 20))
    nav = _navigator(c, g, pose)
    beyond = [r for r in nav.report.rejected if r.reason == "unreachable"]
    assert beyond and all(g.world_to_cell(*r.goal)[1] >= 55 for r in beyond)
    blocked = ~traversable(g)
    spots = MappedBehaviours._lookouts(nav, pose, blocked, 1.0)
    assert spots, "a spot in the room near the strip"
    size, (x, y), note = spots[0]
    r, col = g.world_to_cell(x, y)
    assert not blocked[r, col] and 10 <= r < 60 and col < 50, "reachable, inside the room"
    assert col >= 40, "at the room's edge nearest the strip"
    assert min(np.hypot(x - b.goal[0], y - b.goal[1]) for b in beyond) <= c["ray_max"]
    assert "an unreachable frontier" in note and size == max(b.size for b in beyond)


def test_no_look_out_when_it_is_blacklisted_too_far_or_too_near():
    c, g = _room_and_a_view_beyond_the_wall()
    pose = Pose2D(*g.cell_to_world(35, 20))
    nav = _navigator(c, g, pose)
    blocked = ~traversable(g)
    (_, spot, _), *_ = MappedBehaviours._lookouts(nav, pose, blocked, 1.0)
    nav.blacklist.add(spot, 0.0, "looked from here")
    assert all(np.hypot(s[0] - spot[0], s[1] - spot[1]) > 0.5
               for _, s, _ in MappedBehaviours._lookouts(nav, pose, blocked, 1.0))
    near = Pose2D(spot[0] - 0.3, spot[1], 0.0)
    nav = _navigator(c, g, near)
    assert all(np.hypot(s[0] - near.x, s[1] - near.y) >= 1.0
               for _, s, _ in MappedBehaviours._lookouts(nav, near, blocked, 1.0))
    g.log_odds[30:36, 55:75] = 0.0
    g.log_odds[30:36, 120:130] = -2.0        # a strip 3.5 m past the wall ...
    c["ray_max"] = 3.0         # ... beyond the rays' reach from any look-out
    nav = _navigator(c, g, pose)
    assert MappedBehaviours._lookouts(nav, pose, ~traversable(g), 1.0) == []
