"""How far the base may back up blind: over floor its footprint swept, short of anything occupied."""

import math

import pytest

from fetchd.drivers.types import Pose2D
from fetchd.navigation.backing import room_behind
from fetchd.navigation.grid import OccupancyGrid

from nav_helpers import cfg


def _driven_in(x_from: float, x_to: float) -> OccupancyGrid:
    """A grid whose footprint was swept driving from ``x_from`` to ``x_to`` along y = 0."""
    g = OccupancyGrid(cfg())
    steps = int(round((x_to - x_from) / 0.05))
    for k in range(steps + 1):
        g.mark_swept(x_from + 0.05 * k, 0.0)
    return g


def test_the_way_the_robot_came_in_is_room_to_back_up_to_the_limit():
    g = _driven_in(-1.0, 0.0)
    assert room_behind(g, Pose2D(0.0, 0.0, 0.0), 0.25, 0.35) == pytest.approx(0.34, abs=0.021)


def test_floor_never_swept_behind_is_no_room_beyond_how_far_it_came():
    g = _driven_in(-0.1, 0.0)           # came in 0.1 m only (turned in place before that)
    assert 0.04 <= room_behind(g, Pose2D(0.0, 0.0, 0.0), 0.25, 0.35) <= 0.12, "as far as it came"
    g = _driven_in(-1.0, 0.0)
    assert room_behind(g, Pose2D(0.0, 0.0, math.pi / 2), 0.25, 0.35) == 0.0, "facing across the way in"


def test_something_mapped_behind_since_stops_the_room_short_of_it():
    g = _driven_in(-1.0, 0.0)
    r, c = g.world_to_cell(-0.45, 0.0)
    g.log_odds[r, c] = 5.0               # a chair moved in behind: 0.45 m back, the footprint's edge at 0.25
    room = room_behind(g, Pose2D(0.0, 0.0, 0.0), 0.25, 0.35)
    assert 0.12 <= room <= 0.2
