"""Home by the trail: the way the robot came, loops cut."""

from __future__ import annotations

import math

from fetchd.navigation.trail import retrace


def _polyline(*corners, step=0.05):
    out = []
    for (x0, y0), (x1, y1) in zip(corners, corners[1:]):
        n = max(1, round(math.hypot(x1 - x0, y1 - y0) / step))
        out += [(x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n) for i in range(n)]
    return out + [corners[-1]]


def test_retrace_goes_back_to_home_along_the_way_it_came():
    trail = _polyline((0, 0), (3, 0), (3, 2))
    way = retrace(trail, (0.0, 0.0))
    assert way[0] == (3.0, 2.0) and way[-1] == (0.0, 0.0)
    # every waypoint lies on the driven L (x == 3 going down, then y == 0 going left)
    assert all(abs(x - 3) < 1e-9 or abs(y) < 1e-9 for x, y in way)
    gaps = [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(way, way[1:])]
    assert max(gaps) <= 0.3 + 0.06 and min(gaps[:-1]) >= 0.2   # spacing, plus one trail step at the corner


def test_a_loop_of_exploration_is_cut_out():
    # out to (3, 0), round a 1 m loop back to (2, 0), then off to (2, -2)
    trail = _polyline((0, 0), (3, 0), (3, 1), (2, 1), (2, 0), (2, -2))
    way = retrace(trail, (0.0, 0.0))
    assert not any(x > 2.2 or y > 0.2 for x, y in way), f"the loop was driven again: {way}"
    length = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(way, way[1:]))
    assert length < 4.3   # 2 m back up + 2 m along, not the 7 m driven


def test_home_off_the_trail_is_the_last_step_and_no_trail_gives_nothing():
    way = retrace(_polyline((0, 0), (2, 0)), (-0.5, 0.2))
    assert way[-2] == (0.0, 0.0) and way[-1] == (-0.5, 0.2)
    assert retrace([], (0, 0)) == []
