"""8-connected A* on a blocked-cell mask, with an expansion cap; path simplification.

Rules: moves to the 8 neighbours cost 1 (cardinal) and √2 (diagonal) cells; the
heuristic is the Euclidean distance to the goal (admissible and consistent for
these costs, so the first time the goal is expanded its cost is optimal); a
search that expands ``max_expansions`` cells without reaching the goal stops
and says so, because on a 300 × 300 grid an unbounded search of an unreachable
goal would stall the navigator for a noticeable time. A diagonal move may not
squeeze between two obstacles that touch only at their corners (both side cells
blocked): that gap has zero width. Passing one obstacle corner diagonally is
allowed — the grid the planner sees is already inflated by the robot's radius,
which is the real clearance.

How it is fast: the search loop (:func:`_search`) is compiled by numba, with a
binary heap in numpy arrays, and runs without the GIL (``nogil``), so a plan in
the navigator's thread does not hold up the 50 Hz control loop.
``bench/nav_astar.py`` has the figures against tcod's compiled pathfinders.
numba is imported and the loop compiled on the first plan, not at import:
compiling takes seconds (4–6 s on a 2-core machine; loading it from numba's
on-disk cache, about 0.5 s with numba's import), so start-up should call
:func:`warm_up` before the robot moves. Where no cache directory is writable
the loop is compiled in every process instead (logged once).

Why not a compiled peer as the implementation: none keeps these rules — tcod's ``AStar`` (Euclidean, float
costs) stops when the goal is first *generated*, so its paths are not always
optimal, lets diagonals squeeze between corner-touching obstacles and has no
expansion cap; tcod's ``Pathfinder`` is optimal but with integer costs, an
octile heuristic and no cap; pyastar2d charges diagonals the same as cardinal
moves.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .lines import line_of_sight

log = logging.getLogger(__name__)

SQRT2 = math.sqrt(2.0)
#: heuristic bias towards the goal among equal-f cells (see _search)
TIE = 1.0 + 1e-9

#: _search's status codes
_OK, _CAPPED, _UNREACHABLE = 0, 1, 2


@dataclass(frozen=True)
class PlanResult:
    """The outcome of one search.

    ``status`` is ``"ok"``, ``"unreachable"`` (the goal's free region was
    exhausted), ``"capped"`` (the expansion cap was reached first) or
    ``"invalid"`` (start or goal outside the grid or inside an obstacle);
    ``reason`` says it in words for logs and ``status``.
    """

    status: str
    path: list[tuple[int, int]] = field(default_factory=list)
    cost: float = math.inf
    expansions: int = 0
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def plan(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int],
         max_expansions: int = 50000, weights: np.ndarray | None = None) -> PlanResult:
    """Cheapest 8-connected path from ``start`` to ``goal`` (row, col) avoiding ``blocked`` cells.

    The path lists cells from start to goal, both included; ``cost`` is in cells
    (multiply by the resolution for metres). ``weights`` (same shape, each ≥ 1)
    multiplies the cost of stepping *into* a cell: the navigator crosses unknown
    space at a price this way. Weights ≥ 1 keep the Euclidean heuristic admissible.
    """
    blocked = np.asarray(blocked, dtype=bool)
    if blocked.ndim != 2:
        raise ValueError(f"blocked must be a 2-D mask, got shape {blocked.shape}")
    h, w = blocked.shape
    for name, (r, c) in (("start", start), ("goal", goal)):
        if not (0 <= r < h and 0 <= c < w):
            return PlanResult("invalid", reason=f"{name} cell {(r, c)} is outside the {h}x{w} grid")
        if blocked[r, c]:
            return PlanResult("invalid", reason=f"{name} cell {(r, c)} is inside an (inflated) obstacle")
    if tuple(start) == tuple(goal):
        return PlanResult("ok", [tuple(start)], 0.0, 0, "start is the goal")

    w2 = w + 2  # one blocked cell of padding all round: neighbours never need bounds checks
    free = np.zeros((h + 2, w2), dtype=np.float64)   # per-cell step weight; 0 is blocked
    if weights is None:
        free[1:-1, 1:-1] = ~blocked
    else:
        weights = np.asarray(weights, dtype=np.float64)
        if weights.shape != blocked.shape or not np.all(weights[~blocked] >= 1.0):
            raise ValueError(f"weights must have the mask's shape {blocked.shape} and be >= 1 "
                             "on unblocked cells")
        free[1:-1, 1:-1] = np.where(blocked, 0.0, weights)
    s_idx = (int(start[0]) + 1) * w2 + int(start[1]) + 1
    g_idx = (int(goal[0]) + 1) * w2 + int(goal[1]) + 1
    status, cost, expansions, cells = _compiled()(free.ravel(), w2, s_idx, g_idx, int(max_expansions))
    if status == _OK:
        rows, cols = np.divmod(cells - w2 - 1, w2)
        return PlanResult("ok", list(zip(rows.tolist(), cols.tolist())), float(cost), int(expansions))
    if status == _CAPPED:
        return PlanResult("capped", expansions=int(expansions),
                          reason=f"A* expansion cap of {max_expansions} reached before the goal")
    return PlanResult("unreachable", expansions=int(expansions),
                      reason=f"goal {(int(goal[0]), int(goal[1]))} is not reachable from "
                             f"{(int(start[0]), int(start[1]))} through free space")


def warm_up() -> float:
    """Compile the search (or load it from numba's cache) with a plan on a tiny grid; seconds taken.

    The first :func:`plan` in a process pays this otherwise: call it at start-up,
    before the robot moves, not from a thread the control loop waits on.
    """
    t0 = time.perf_counter()
    res = plan(np.zeros((3, 3), dtype=bool), (0, 0), (2, 2))
    if not res.ok:
        raise RuntimeError(f"A* warm-up plan failed: {res.reason}")
    return time.perf_counter() - t0


def _search(free, w2, s_idx, g_idx, max_expansions):
    """A* over the padded cell weights ``free`` (flat float64, row stride ``w2``; 0 is blocked, a
    step into a cell costs its weight times the step length), compiled by numba.

    Returns ``(status, cost, expansions, path)``, the path as flat cell indices
    from start to goal (empty unless the status is ``_OK``). The open set is a
    binary heap of ``(f, cell)`` in two arrays, with each open cell's slot in
    ``slot`` so that a cell whose cost improves moves up in place rather than
    being pushed again (no stale entries to pop and skip: 40% fewer pops on
    the bench's open grid). ``f``
    carries a 1e-9 relative bias towards the goal (``h × TIE``) so that among
    equal-cost cells the one nearer the goal comes out first, which saves
    expanding whole plateaus of ties in open space and never reorders cells
    whose ``f`` differ by more than rounding. The cap counts cells expanded;
    the goal reaching the top of the heap ends the search before the cap is
    checked.
    """
    n = free.size
    gr, gc = g_idx // w2, g_idx % w2
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    slot = np.full(n, -1, dtype=np.int32)        # heap slot of an open cell; -1 never opened, -2 closed
    cap = 1024
    hf = np.empty(cap, dtype=np.float64)
    hc = np.empty(cap, dtype=np.int64)
    d_off = np.array([1, -1, w2, -w2, w2 + 1, w2 - 1, -w2 + 1, -w2 - 1], dtype=np.int64)
    d_row = np.array([0, 0, 1, -1, 1, 1, -1, -1], dtype=np.int64)
    d_col = np.array([1, -1, 0, 0, 1, -1, 1, -1], dtype=np.int64)
    eps = 1e-9
    sr, sc = s_idx // w2, s_idx % w2
    g[s_idx] = 0.0
    hf[0] = math.sqrt(float((sr - gr) ** 2 + (sc - gc) ** 2))
    hc[0] = s_idx
    slot[s_idx] = 0
    size = 1
    expansions = 0
    status = _UNREACHABLE
    while size > 0:
        cur = hc[0]
        if cur == g_idx:
            status = _OK
            break
        if expansions >= max_expansions:
            status = _CAPPED
            break
        slot[cur] = -2                          # pop: the last entry sifts down from the top
        size -= 1
        if size > 0:
            lf, lc = hf[size], hc[size]
            i = 0
            while True:
                m = 2 * i + 1
                if m >= size:
                    break
                if m + 1 < size and hf[m + 1] < hf[m]:
                    m += 1
                if not hf[m] < lf:
                    break
                hf[i], hc[i] = hf[m], hc[m]
                slot[hc[i]] = i
                i = m
            hf[i], hc[i] = lf, lc
            slot[lc] = i
        expansions += 1
        g0 = g[cur]
        dy, dx = cur // w2 - gr, cur % w2 - gc
        for k in range(8):
            nb = cur + d_off[k]
            if not free[nb]:
                continue
            at = slot[nb]
            if at == -2:                        # closed: final (the heuristic is consistent)
                continue
            if k < 4:
                ng = g0 + free[nb]
            elif free[cur + d_off[k] - d_col[k]] or free[cur + d_col[k]]:
                ng = g0 + SQRT2 * free[nb]      # not between two blocked side cells
            else:
                continue
            if not ng < g[nb] - eps:
                continue
            g[nb] = ng
            parent[nb] = cur
            y, x = dy + d_row[k], dx + d_col[k]
            f = ng + math.sqrt(float(x * x + y * y)) * TIE
            if at == -1:                        # a new entry at the bottom ...
                if size == cap:
                    cap *= 2
                    hf2 = np.empty(cap, dtype=np.float64)
                    hc2 = np.empty(cap, dtype=np.int64)
                    hf2[:size] = hf[:size]
                    hc2[:size] = hc[:size]
                    hf, hc = hf2, hc2
                i = size
                size += 1
            else:                               # ... or a lower f for an open one
                i = at
            while i > 0:                        # sift up
                p = (i - 1) >> 1
                if not f < hf[p]:
                    break
                hf[i], hc[i] = hf[p], hc[p]
                slot[hc[i]] = i
                i = p
            hf[i], hc[i] = f, nb
            slot[nb] = i
    if status != _OK:
        return status, np.inf, expansions, np.empty(0, dtype=np.int64)
    length = 0
    cur = g_idx
    while cur != -1:
        length += 1
        cur = parent[cur]
    path = np.empty(length, dtype=np.int64)
    cur = g_idx
    for j in range(length - 1, -1, -1):
        path[j] = cur
        cur = parent[cur]
    return status, g[g_idx], expansions, path


_jitted = None
_jit_lock = threading.Lock()


def _compiled():
    """:func:`_search` compiled by ``numba.njit(cache=True, nogil=True)``, made on first use.

    numba is imported here rather than at module import (it adds about 0.2 s).
    When no cache directory is writable (numba refuses ``cache=True``: read-only
    install, no writable home or ``NUMBA_CACHE_DIR``) it compiles without the
    cache, in every process.
    """
    global _jitted
    if _jitted is None:
        with _jit_lock:
            if _jitted is None:
                import numba
                try:
                    _jitted = numba.njit(cache=True, nogil=True)(_search)
                except RuntimeError as e:        # "cannot cache function ...: no locator available"
                    log.warning("A* compiled without numba's cache (%s); set NUMBA_CACHE_DIR to a "
                                "writable directory to keep the compiled search between runs", e)
                    _jitted = numba.njit(nogil=True)(_search)
    return _jitted


def path_cost(path: list[tuple[int, int]]) -> float:
    """Length of a cell path in cells: 1 per cardinal step, √2 per diagonal one."""
    total = 0.0
    for (r0, c0), (r1, c1) in zip(path, path[1:]):
        total += SQRT2 if (r0 != r1 and c0 != c1) else 1.0
    return total


def simplify(path: list[tuple[int, int]], blocked: np.ndarray, spacing_cells: float) -> list[tuple[int, int]]:
    """Waypoints about ``spacing_cells`` apart, each in line of sight of the next.

    From each kept waypoint, the next is the farthest later path cell that is
    at most ``spacing_cells`` away and visible through unblocked cells; the goal
    is always kept. A follower steering straight between waypoints then stays in
    cells the planner knows are clear, and the robot does not stop-and-turn at
    every grid step.
    """
    if len(path) <= 2:
        return list(path)
    out = [path[0]]
    i = 0
    n = len(path)
    lim2 = spacing_cells * spacing_cells
    while i < n - 1:
        r0, c0 = path[i]
        best = i + 1
        for j in range(i + 1, n):
            r1, c1 = path[j]
            if (r1 - r0) ** 2 + (c1 - c0) ** 2 > lim2:
                break
            if line_of_sight(blocked, r0, c0, r1, c1):
                best = j
        out.append(path[best])
        i = best
    return out


def nearest_free(blocked: np.ndarray, cell: tuple[int, int], max_radius: float) -> tuple[int, int] | None:
    """The unblocked cell nearest ``cell`` within ``max_radius`` cells (``cell`` itself if free), or None.

    Used when the robot stands inside the inflated margin of an obstacle (it
    drove close to a wall) or the goal is the target object itself: plan from or
    to the nearest cell the planner accepts.
    """
    r, c = cell
    h, w = blocked.shape
    if 0 <= r < h and 0 <= c < w and not blocked[r, c]:
        return (r, c)
    k = int(math.ceil(max_radius))
    r0, r1, c0, c1 = max(0, r - k), min(h, r + k + 1), max(0, c - k), min(w, c + k + 1)
    if r0 >= r1 or c0 >= c1:
        return None
    rr, cc = np.nonzero(~blocked[r0:r1, c0:c1])
    if rr.size == 0:
        return None
    d2 = (rr + r0 - r) ** 2 + (cc + c0 - c) ** 2
    i = int(np.argmin(d2))
    if d2[i] > max_radius * max_radius:
        return None
    return (int(rr[i] + r0), int(cc[i] + c0))
