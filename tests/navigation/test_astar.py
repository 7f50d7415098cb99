"""A*: optimal cost against a reference Dijkstra, the expansion cap, inflation, the corner rule, compiling."""

import math

import numpy as np
import pytest

from fetchd.navigation.astar import SQRT2, path_cost, plan, simplify
from fetchd.navigation.grid import inflate
from fetchd.navigation.lines import line_of_sight

from nav_helpers import dijkstra_cost


def random_grid(seed: int, n: int = 40, density: float = 0.3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    blocked = rng.random((n, n)) < density
    blocked[0, 0] = blocked[-1, -1] = False
    return blocked


def assert_valid_path(blocked, path, start, goal):
    assert path[0] == tuple(start) and path[-1] == tuple(goal)
    for (r0, c0), (r1, c1) in zip(path, path[1:]):
        assert max(abs(r1 - r0), abs(c1 - c0)) == 1
        assert not blocked[r1, c1]
        if r0 != r1 and c0 != c1:
            assert not (blocked[r1, c0] and blocked[r0, c1]), "squeezed between corner-touching obstacles"


@pytest.mark.parametrize("seed", range(12))
def test_cost_equals_reference_optimum_on_random_grids(seed):
    blocked = random_grid(seed)
    start, goal = (0, 0), (39, 39)
    ref = dijkstra_cost(blocked, start, goal)
    res = plan(blocked, start, goal)
    if math.isinf(ref):
        assert res.status == "unreachable" and "not reachable" in res.reason
    else:
        assert res.ok, res.reason
        assert res.cost == pytest.approx(ref, abs=1e-9)
        assert path_cost(res.path) == pytest.approx(ref, abs=1e-9)
        assert_valid_path(blocked, res.path, start, goal)


def test_known_grids():
    open_grid = np.zeros((10, 10), bool)
    assert plan(open_grid, (0, 0), (9, 9)).cost == pytest.approx(9 * SQRT2)
    assert plan(open_grid, (0, 0), (0, 9)).cost == pytest.approx(9.0)
    assert plan(open_grid, (0, 0), (3, 9)).cost == pytest.approx(6 + 3 * SQRT2)
    wall = open_grid.copy()
    wall[:9, 5] = True                     # a wall with a gap at the bottom row
    res = plan(wall, (0, 0), (0, 9))
    assert res.ok and all(c != 5 or r == 9 for r, c in res.path)
    assert res.cost == pytest.approx(dijkstra_cost(wall, (0, 0), (0, 9)))


def test_no_squeezing_between_corner_touching_obstacles():
    g = np.zeros((2, 2), bool)
    g[0, 1] = g[1, 0] = True
    assert plan(g, (0, 0), (1, 1)).status == "unreachable"
    one = np.zeros((2, 2), bool)
    one[0, 1] = True                       # one corner: passing it diagonally is allowed
    res = plan(one, (0, 0), (1, 1))
    assert res.ok and res.cost == pytest.approx(SQRT2)


def test_expansion_cap_is_honoured_and_reported():
    blocked = np.zeros((300, 300), bool)
    blocked[:, 150] = True                 # the goal is unreachable: the search would visit half the grid
    res = plan(blocked, (150, 10), (150, 290), max_expansions=5000)
    assert res.status == "capped" and 4000 < res.expansions <= 5000
    assert "expansion cap of 5000" in res.reason
    assert plan(blocked, (150, 10), (150, 290), max_expansions=10 ** 6).status == "unreachable"
    open_grid = np.zeros((300, 300), bool)
    assert plan(open_grid, (0, 0), (0, 200), max_expansions=200).ok      # 200 expansions suffice here
    assert plan(open_grid, (0, 0), (0, 200), max_expansions=199).status == "capped"


def test_invalid_start_and_goal():
    g = np.zeros((5, 5), bool)
    g[2, 2] = True
    assert "inside an (inflated) obstacle" in plan(g, (2, 2), (0, 0)).reason
    assert "goal cell (2, 2) is inside" in plan(g, (0, 0), (2, 2)).reason
    assert "outside the 5x5 grid" in plan(g, (0, 0), (9, 0)).reason
    assert plan(g, (1, 1), (1, 1)).cost == 0.0


def test_inflation_keeps_the_path_clear_by_the_radius():
    obstacles = np.zeros((60, 60), bool)
    obstacles[10:50, 30] = True
    radius = 4.0
    blocked = inflate(obstacles, radius)
    assert blocked[30, 26] and not blocked[30, 25] and blocked[6, 30] and not blocked[5, 30]
    res = plan(blocked, (30, 5), (30, 55))
    assert res.ok
    oy, ox = np.nonzero(obstacles)
    for r, c in res.path:
        assert np.min(np.hypot(oy - r, ox - c)) > radius
    assert res.cost == pytest.approx(dijkstra_cost(blocked, (30, 5), (30, 55)))


def test_simplify_spacing_and_line_of_sight():
    blocked = np.zeros((80, 80), bool)
    blocked[20:80, 40] = True
    res = plan(blocked, (70, 10), (70, 70))
    wps = simplify(res.path, blocked, spacing_cells=20)
    assert wps[0] == res.path[0] and wps[-1] == res.path[-1]
    assert len(wps) < len(res.path) / 4
    for (r0, c0), (r1, c1) in zip(wps, wps[1:]):
        assert math.hypot(r1 - r0, c1 - c0) <= 20 + 1e-9
        assert line_of_sight(blocked, r0, c0, r1, c1)
    straight = plan(np.zeros((5, 100), bool), (2, 0), (2, 99)).path
    assert len(simplify(straight, np.zeros((5, 100), bool), 20)) == 6


def test_agrees_with_tcod_where_installed():
    tcod = pytest.importorskip("tcod")
    for seed in range(4):
        rng = np.random.default_rng(100 + seed)
        blocked = np.zeros((120, 120), bool)
        for _ in range(40):
            r, c = rng.integers(0, 110, 2)
            blocked[r:r + rng.integers(2, 10), c:c + rng.integers(2, 10)] = True
        blocked[0:2, 0:2] = blocked[-2:, -2:] = False
        # tcod lets diagonals squeeze between corner-touching obstacles; compare only where none exist
        pinch = (blocked[:-1, 1:] & blocked[1:, :-1] & ~blocked[:-1, :-1] & ~blocked[1:, 1:]) | \
                (blocked[:-1, :-1] & blocked[1:, 1:] & ~blocked[:-1, 1:] & ~blocked[1:, :-1])
        if pinch.any():
            continue
        ours = plan(blocked, (0, 0), (119, 119))
        astar = tcod.path.AStar((~blocked).astype(np.float32), diagonal=SQRT2)
        theirs = [(0, 0)] + [(y, x) for x, y in astar.get_path(0, 0, 119, 119)]
        assert ours.cost == pytest.approx(path_cost(theirs), abs=1e-6)


def test_plan_path_in_world_coordinates_moves_start_and_goal_out_of_the_margin():
    from fetchd.drivers.types import Pose2D
    from fetchd.navigation.astar import nearest_free
    from fetchd.navigation.grid import OccupancyGrid
    from fetchd.navigation.planner import plan_path
    from nav_helpers import cfg
    c = cfg(grid_size=100, footprint_margin=0.075, waypoint_spacing=1.0)   # clearance radius 0.25 m
    g = OccupancyGrid(c, origin=Pose2D(0.0, 0.0))
    g.log_odds[:] = -1.0
    g.log_odds[20:80, 50] = 1.0                       # a 3 m wall at x = 0.025 .. 0.05
    p = plan_path(g, (-1.0, 0.0), (1.0, 0.0), c)
    assert p.ok and p.waypoints[0] == (-1.0, 0.0)
    assert abs(p.waypoints[-1][0] - 1.0) < 0.05 and abs(p.waypoints[-1][1]) < 0.05
    assert p.cost > 3.0, "around the wall, not through it"
    for (x0, y0), (x1, y1) in zip(p.waypoints, p.waypoints[1:]):
        assert math.hypot(x1 - x0, y1 - y0) <= 1.0 + 0.08
    near_wall = plan_path(g, (-0.1, 0.0), (1.0, 0.0), c)   # start inside the 0.25 m margin
    assert near_wall.ok
    target = plan_path(g, (-1.0, 0.0), (0.04, 0.0), c)      # the goal is the wall itself
    assert target.status == "invalid" and "inside an obstacle" in target.reason
    assert plan_path(g, (-1.0, 0.0), (0.04, 0.0), c, goal_radius=0.4).ok
    blocked = np.ones((5, 5), bool)
    assert nearest_free(blocked, (2, 2), 3) is None
    blocked[0, 4] = False
    assert nearest_free(blocked, (2, 2), 3) == (0, 4) and nearest_free(blocked, (2, 2), 2) is None


@pytest.mark.parametrize("seed", range(12))
def test_cost_equals_reference_optimum_on_larger_grids(seed):
    """Wider fronts than 40 x 40: many open cells get cheaper while queued (moved up the heap in place)."""
    blocked = random_grid(seed, n=60, density=0.25)
    start, goal = (0, 0), (59, 59)
    ref = dijkstra_cost(blocked, start, goal)
    res = plan(blocked, start, goal)
    if math.isinf(ref):
        assert res.status == "unreachable"
    else:
        assert res.ok and res.cost == pytest.approx(ref, abs=1e-9)
        assert path_cost(res.path) == pytest.approx(ref, abs=1e-9)
        assert_valid_path(blocked, res.path, start, goal)


def test_wide_search_on_a_300_grid():
    open_grid = np.zeros((300, 300), bool)
    wide = plan(open_grid, (10, 20), (280, 200))           # floods thousands of cells (Euclidean h)
    assert wide.ok and wide.cost == pytest.approx(180 * SQRT2 + 90)
    assert 1000 < wide.expansions <= 50000
    assert_valid_path(open_grid, wide.path, (10, 20), (280, 200))
    capped = plan(open_grid, (10, 20), (280, 200), max_expansions=wide.expansions - 1)
    assert capped.status == "capped" and capped.expansions == wide.expansions - 1


def test_warm_up_compiles_the_search_without_gil():
    from fetchd.navigation import astar
    assert astar.warm_up() >= 0.0
    compiled = astar._compiled()
    assert compiled is astar._compiled()                   # compiled once per process
    assert compiled.targetoptions.get("nogil") is True     # the control loop keeps running meanwhile
    assert plan(np.zeros((3, 3), bool), (0, 0), (2, 2)).expansions == 2


def test_compiles_without_the_cache_where_no_cache_directory_is_writable(monkeypatch, caplog):
    """numba refuses cache=True (RuntimeError) when neither __pycache__ nor a cache dir is writable."""
    import sys
    import types

    from fetchd.navigation import astar
    asked = []

    def njit(**options):
        asked.append(options)
        if options.get("cache"):
            raise RuntimeError("cannot cache function '_search': no locator available for file 'astar.py'")
        return lambda fn: ("compiled", fn, options)

    monkeypatch.setitem(sys.modules, "numba", types.SimpleNamespace(njit=njit))
    monkeypatch.setattr(astar, "_jitted", None)
    with caplog.at_level("WARNING", logger="fetchd.navigation.astar"):
        assert astar._compiled() == ("compiled", astar._search, {"nogil": True})
    assert asked == [{"cache": True, "nogil": True}, {"nogil": True}]
    assert "without numba's cache" in caplog.text and "NUMBA_CACHE_DIR" in caplog.text


def test_weights_price_cells_and_keep_the_path_optimal():
    """A band of costly cells across an open grid: the plan goes round it when that is cheaper,
    through it when not, and its cost counts the weights."""
    import numpy as _np
    from fetchd.navigation import astar as _astar
    blocked = _np.zeros((21, 21), dtype=bool)
    weights = _np.ones((21, 21))
    weights[:, 10] = 3.0                       # a full-height band: must be crossed
    res = _astar.plan(blocked, (10, 0), (10, 20), weights=weights)
    assert res.ok and abs(res.cost - (20 + 2.0)) < 1e-6   # 20 steps, one of them at 3x
    weights[2:, 10] = 50.0                     # now cheap only at the top: go round by row 0-1
    res = _astar.plan(blocked, (10, 0), (10, 20), weights=weights)
    assert res.ok and min(r for r, _ in res.path) <= 1
    with pytest.raises(ValueError):
        _astar.plan(blocked, (0, 0), (1, 1), weights=_np.zeros((21, 21)))
