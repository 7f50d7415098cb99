"""Look-out spots scored on the map: open floor with a line of sight, unknown floor, or blocked."""

from __future__ import annotations

from fetchd.navigation.grid import OccupancyGrid
from fetchd.navigation.lookout import BLOCKED, FREE, UNKNOWN, best_spot, lookout_scores
from fetchd.navigation.params import navigation_config


def _room() -> OccupancyGrid:
    """A 6 m grid at 5 cm: free floor over x, y in [-2, 2] m, a wall along x = 0.5 for y > 0."""
    g = OccupancyGrid(navigation_config(grid_size=120))
    r0, c0 = g.world_to_cell(-2.0, -2.0)
    r1, c1 = g.world_to_cell(2.0, 2.0)
    g.log_odds[r0:r1, c0:c1] = -3.0
    wr, wc = g.world_to_cell(0.5, 0.0)
    g.log_odds[wr:r1, wc:wc + 2] = 3.0
    return g


def test_spots_on_open_floor_in_sight_of_the_thing_are_free():
    g = _room()
    assert lookout_scores(g, [(-1.0, -1.0), (1.5, -1.0)], (0.0, -1.0)) == [FREE, FREE]


def test_a_wall_between_the_spot_and_the_thing_blocks_it():
    g = _room()
    # (1.5, 1.0) is open floor, but the wall at x = 0.5 stands between it and (-0.5, 1.0)
    assert lookout_scores(g, [(1.5, 1.0), (-1.5, 1.0)], (-0.5, 1.0)) == [BLOCKED, FREE]


def test_a_spot_in_an_obstacle_s_margin_or_off_the_map_is_blocked():
    g = _room()
    near_wall = (0.5 - 0.1, 1.0)       # 0.1 m from the wall: inside the robot's radius
    assert lookout_scores(g, [near_wall, (40.0, 0.0)], (-1.0, 1.0)) == [BLOCKED, BLOCKED]


def test_unknown_floor_clear_of_obstacles_is_unknown_and_ranks_below_free():
    g = _room()
    spots = [(2.5, -1.0), (1.5, -1.0)]       # beyond the mapped floor, then on it
    scores = lookout_scores(g, spots, (1.0, -1.0))
    assert scores == [UNKNOWN, FREE]
    assert best_spot(spots, scores) == (1.5, -1.0)
    assert best_spot(spots, [UNKNOWN, BLOCKED]) == (2.5, -1.0)
    assert best_spot(spots, [BLOCKED, BLOCKED]) is None
