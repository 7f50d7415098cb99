"""An approach's path ends on the target's side of its table, not at the nearest edge across it."""

from __future__ import annotations

import math

from nav_helpers import stub_navigator


def _room_with_a_table(nav, depth: float = 0.6):
    """Free floor all round; a table ``depth`` deep (x from 0.55) and 0.6 m wide, with the target
    0.15 m in from its far edge."""
    g = nav.grid
    g.log_odds[:] = -3.0
    g.certain[:] = True
    n = round(depth / 0.05) + 1
    for x in [0.55 + 0.05 * i for i in range(n)]:
        for y in [-0.3 + 0.05 * j for j in range(13)]:
            r, c = g.world_to_cell(x, y)
            g.log_odds[r, c] = 3.0
    return (0.55 + depth - 0.15, 0.0)


def test_the_path_goes_round_the_table_to_where_the_creep_can_finish(tmp_path):
    nav, _, _ = stub_navigator(tmp_path, grid_size=160)
    target = _room_with_a_table(nav)
    route = nav._approach_route((-0.5, 0.0), target, 0.35)
    assert route.ok
    end = route.waypoints[-1]
    assert math.hypot(end[0] - target[0], end[1] - target[1]) <= 0.35 + 0.1 + 1e-6
    assert end[0] > 0.6, f"the path ends at {end}, across the table from the target"


def test_with_no_floor_near_enough_the_loose_reach_still_gives_a_path(tmp_path):
    nav, _, _ = stub_navigator(tmp_path, grid_size=160)
    target = _room_with_a_table(nav, depth=0.45)
    g = nav.grid
    for x in [1.0 + 0.05 * i for i in range(20)]:        # a wall right behind the table's far side
        for y in [-2.0 + 0.05 * j for j in range(80)]:
            r, c = g.world_to_cell(x, y)
            g.log_odds[r, c] = 3.0
    for y in [0.3 + 0.05 * j for j in range(30)] + [-0.3 - 0.05 * j for j in range(30)]:
        for x in (0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95):
            r, c = g.world_to_cell(x, y)
            g.log_odds[r, c] = 3.0                         # and shelves either side of it
    route = nav._approach_route((-0.5, 0.0), target, 0.35)
    assert route.ok
    end = route.waypoints[-1]
    assert 0.35 + 0.1 < math.hypot(end[0] - target[0], end[1] - target[1]) <= 0.35 + 0.35 + 1e-6
