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
    assert retrace(_polyline((0, 0), (2, 0)), (-0.5, 0.2), near=0.5) == [], "never within 0.5 m of it"
    assert retrace(_polyline((0, 0), (2, 0)), (-0.3, 0.2), near=0.5)[-1] == (-0.3, 0.2)


def test_the_planner_can_follow_a_diagonal_trail_where_nothing_else_is_traversable():
    """The trail keeps a driven doorway open through the inflation; drawn 8-connected, a
    diagonal trail would be corner-to-corner steps A* refuses, so it is drawn 4-connected."""
    import numpy as np

    from fetchd.navigation.grid import OccupancyGrid
    from fetchd.navigation.params import navigation_config
    from fetchd.navigation.route import plan_route, traversable
    g = OccupancyGrid(navigation_config(grid_size=80))
    for x, y in _polyline((-1.0, -0.7), (1.0, 0.6)):     # a drive at about 33 degrees
        g.mark_swept(x, y)
    g.swept[:] = False                                   # only the trail: the rest is unknown
    trav = traversable(g)
    assert np.array_equal(trav, g.trail.astype(bool))
    assert plan_route(g, (-1.0, -0.7), (1.0, 0.6)).ok


def test_a_route_leaves_a_trail_that_hugs_a_table_for_clear_floor():
    """The trail the robot crept along a table's edge is inside the inflated margin: a plan may use
    it (it did drive there) but pays for each step, so the route home steps off it into clear floor
    at once rather than follow it along the table, where the reactive check would stop it."""
    import numpy as np

    from fetchd.navigation.grid import OccupancyGrid
    from fetchd.navigation.params import navigation_config
    from fetchd.navigation.route import clear_of_obstacles, plan_route
    g = OccupancyGrid(navigation_config(grid_size=160))
    g.log_odds[20:140, 20:140] = -3.0          # a room, mapped free
    g.log_odds[70:90, 60:100] = 3.0            # a table
    for c in range(58, 103):                   # a drive along its edge, 0.2 m from it
        g.mark_swept(*g.cell_to_world(66, c))
    g.swept[:] = False
    start, goal = g.cell_to_world(66, 102), g.cell_to_world(66, 58)
    route = plan_route(g, start, goal)
    assert route.ok
    clear = clear_of_obstacles(g)
    pts = [(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
           for a, b in zip(route.waypoints, route.waypoints[1:]) for t in np.linspace(0.0, 1.0, 20)]
    away = [p for p in pts if min(math.hypot(p[0] - q[0], p[1] - q[1]) for q in (start, goal)) > 0.25]
    rows, cols = g.world_to_cell(np.array([p[0] for p in away]), np.array([p[1] for p in away]))
    assert clear[rows, cols].all(), "off the table's margin but for the first and last steps"
