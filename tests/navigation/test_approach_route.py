"""An approach's path ends where the creep can finish: on the target's side of its table, across
unknown floor when that side is not mapped yet."""

from __future__ import annotations

import math

from nav_helpers import stub_navigator


def _fill(g, x0, x1, y0, y1, log_odds, certain=True):
    """Set every cell whose centre lies in [x0, x1) x [y0, y1)."""
    r0, c0 = g.world_to_cell(x0, y0)
    r1, c1 = g.world_to_cell(x1, y1)
    rows, cols = sorted((r0, r1)), sorted((c0, c1))
    g.log_odds[rows[0]:rows[1], cols[0]:cols[1]] = log_odds
    g.certain[rows[0]:rows[1], cols[0]:cols[1]] = certain


def _room_with_a_table(nav, depth: float = 0.5):
    """Free floor all round; a table ``depth`` deep (x from 0.55) and 0.6 m wide, with the target
    0.15 m in from its far edge; the floor at the near edge is 0.55-0.6 m from the target."""
    g = nav.grid
    g.log_odds[:] = -3.0
    g.certain[:] = True
    _fill(g, 0.55, 0.55 + depth, -0.3, 0.3, 3.0)
    return (0.55 + depth - 0.15, 0.0)


def test_the_path_goes_round_the_table_to_the_floor_nearest_the_target(tmp_path):
    """The mapped case (the planner's goal is the free cell nearest the target): a spec, which the
    loose reach alone also meets; the next test is the one the unknown-floor fallback decides."""
    nav, _, _ = stub_navigator(tmp_path, grid_size=160)
    target = _room_with_a_table(nav)
    route = nav._approach_route((-0.5, 0.0), target, 0.35)
    assert route.ok
    end = route.waypoints[-1]
    assert math.hypot(end[0] - target[0], end[1] - target[1]) <= 0.35 + 0.1 + 1e-6
    assert end[0] > 0.6, f"the path ends at {end}, across the table from the target"


def test_the_targets_side_unmapped_yet_is_reached_across_unknown_floor(tmp_path):
    nav, _, _ = stub_navigator(tmp_path, grid_size=160)
    target = _room_with_a_table(nav)
    _fill(nav.grid, 1.05, 4.0, -4.0, 4.0, 0.0, certain=False)     # nothing seen beyond the table yet
    route = nav._approach_route((-0.5, 0.0), target, 0.35)
    assert route.ok and "unknown" in route.reason, route.reason
    end = route.waypoints[-1]
    assert math.hypot(end[0] - target[0], end[1] - target[1]) <= 0.35 + 0.1 + 1e-6


def test_with_no_floor_near_enough_the_loose_reach_still_gives_a_path(tmp_path):
    nav, _, _ = stub_navigator(tmp_path, grid_size=160)
    target = _room_with_a_table(nav)
    _fill(nav.grid, 1.05, 4.0, -4.0, 4.0, 3.0)          # a wall right behind the table's far side
    _fill(nav.grid, 0.55, 1.05, 0.3, 4.0, 3.0)          # and shelves either side of it
    _fill(nav.grid, 0.55, 1.05, -4.0, -0.3, 3.0)
    route = nav._approach_route((-0.5, 0.0), target, 0.35)
    assert route.ok
    end = route.waypoints[-1]
    assert 0.35 + 0.1 < math.hypot(end[0] - target[0], end[1] - target[1]) <= 0.35 + 0.35 + 1e-6
