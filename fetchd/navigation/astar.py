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

How it is fast enough in Python: A* is one expansion at a time, each
depending on the last, so it starts as a hand-tuned heapq loop — free space a
padded ``bytes`` object (no bounds checks), cost-so-far and parents in dicts
holding only the cells touched, the eight moves unrolled. That is the fastest
form while the search threads a corridor or runs straight at the goal. Once it
floods a wide front (open rooms, clutter: thousands of expansions, a long open
list) it hands its state to a batched, label-correcting continuation that
expands a whole band of ``f`` per round with a dozen numpy calls (2–4× faster
there, still optimal; see :func:`_wave`). A purely vectorised wavefront would
need one round per step of the path, slower than the loop when A* expands
little more than the path. ``bench/nav_astar.py`` has the figures: within 2× of
tcod's compiled pathfinder where the search is narrow, 4–20× behind it where
tens of thousands of cells must be expanded.

Why not a compiled peer as the implementation: none keeps these rules — tcod's ``AStar`` (Euclidean, float
costs) stops when the goal is first *generated*, so its paths are not always
optimal, lets diagonals squeeze between corner-touching obstacles and has no
expansion cap; tcod's ``Pathfinder`` is optimal but with integer costs, an
octile heuristic and no cap; pyastar2d charges diagonals the same as cardinal
moves.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from .lines import line_of_sight

SQRT2 = math.sqrt(2.0)
#: heuristic bias towards the goal among equal-f cells (see _search)
TIE = 1.0 + 1e-9
#: hand a search over to the batched form after this many expansions ...
WAVE_AFTER = 2000
#: ... if its open list is at least this long (a wide front, where batches pay off)
WAVE_MIN_OPEN = 150
#: width of the f band expanded per batch, in cells of cost
WAVE_BAND = 1.5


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
         max_expansions: int = 50000) -> PlanResult:
    """Cheapest 8-connected path from ``start`` to ``goal`` (row, col) avoiding ``blocked`` cells.

    The path lists cells from start to goal, both included; ``cost`` is in cells
    (multiply by the resolution for metres).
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
    padded = np.zeros((h + 2, w2), dtype=np.uint8)
    padded[1:-1, 1:-1] = ~blocked
    return _search(padded.tobytes(), w2, start, goal, int(max_expansions), WAVE_AFTER)


def _search(free: bytes, w2: int, start, goal, max_expansions: int, switch_after: int) -> PlanResult:
    """The A* loop over the padded free-cell bytes (row stride ``w2``).

    The eight moves are written out rather than looped over: this loop is the
    planner's whole cost, and unrolling it removes a tuple unpack and a bounds
    test per neighbour (about 15% faster than the loop form). Heap entries are
    ``(f, cell)``; ``f`` carries a 1e-9 relative bias towards the goal
    (``h × TIE``) so that among equal-cost cells the one nearer the goal comes
    out first, which saves expanding whole plateaus of ties in open space and
    never reorders cells whose ``f`` differ by more than rounding.

    After ``switch_after`` expansions with a wide open list (the search is
    flooding an open or cluttered area rather than threading a corridor) the
    search continues in :func:`_wave`, from exactly this state.
    """
    sr, sc = start[0] + 1, start[1] + 1
    gr, gc = goal[0] + 1, goal[1] + 1
    s_idx, g_idx = sr * w2 + sc, gr * w2 + gc
    sqrt = math.sqrt
    push, pop = heapq.heappush, heapq.heappop
    inf, d2, tie, eps = math.inf, SQRT2, TIE, 1e-9
    g = {s_idx: 0.0}
    get = g.get
    parent = {s_idx: -1}
    closed = bytearray(len(free))
    heap = [(sqrt((sr - gr) ** 2 + (sc - gc) ** 2), s_idx)]
    expansions = 0
    n_, s_ = -w2, w2
    while heap:
        entry = pop(heap)
        cur = entry[1]
        if closed[cur]:
            continue
        if cur == g_idx:
            return PlanResult("ok", _walk_back(parent, cur, w2), g[cur], expansions)
        if expansions >= max_expansions:
            return PlanResult("capped", expansions=expansions,
                              reason=f"A* expansion cap of {max_expansions} reached before the goal")
        if expansions == switch_after and len(heap) >= WAVE_MIN_OPEN:
            heap.append(entry)                  # not expanded yet: it stays open
            return _wave(free, w2, g_idx, g, parent, closed, heap, expansions, max_expansions)
        closed[cur] = 1
        expansions += 1
        gc0 = g[cur]
        r, c = divmod(cur, w2)
        dy, dx = r - gr, c - gc
        fe, fw, fs, fn = free[cur + 1], free[cur - 1], free[cur + s_], free[cur + n_]
        # cardinal moves, cost 1
        if fe:
            nb, ng = cur + 1, gc0 + 1.0
            if ng < get(nb, inf) - eps:
                g[nb] = ng; parent[nb] = cur; x = dx + 1
                push(heap, (ng + sqrt(x * x + dy * dy) * tie, nb))
        if fw:
            nb, ng = cur - 1, gc0 + 1.0
            if ng < get(nb, inf) - eps:
                g[nb] = ng; parent[nb] = cur; x = dx - 1
                push(heap, (ng + sqrt(x * x + dy * dy) * tie, nb))
        if fs:
            nb, ng = cur + s_, gc0 + 1.0
            if ng < get(nb, inf) - eps:
                g[nb] = ng; parent[nb] = cur; y = dy + 1
                push(heap, (ng + sqrt(dx * dx + y * y) * tie, nb))
        if fn:
            nb, ng = cur + n_, gc0 + 1.0
            if ng < get(nb, inf) - eps:
                g[nb] = ng; parent[nb] = cur; y = dy - 1
                push(heap, (ng + sqrt(dx * dx + y * y) * tie, nb))
        # diagonal moves, cost sqrt(2): not between two blocked side cells
        if fs or fe:
            nb = cur + s_ + 1
            if free[nb]:
                ng = gc0 + d2
                if ng < get(nb, inf) - eps:
                    g[nb] = ng; parent[nb] = cur; x = dx + 1; y = dy + 1
                    push(heap, (ng + sqrt(x * x + y * y) * tie, nb))
        if fs or fw:
            nb = cur + s_ - 1
            if free[nb]:
                ng = gc0 + d2
                if ng < get(nb, inf) - eps:
                    g[nb] = ng; parent[nb] = cur; x = dx - 1; y = dy + 1
                    push(heap, (ng + sqrt(x * x + y * y) * tie, nb))
        if fn or fe:
            nb = cur + n_ + 1
            if free[nb]:
                ng = gc0 + d2
                if ng < get(nb, inf) - eps:
                    g[nb] = ng; parent[nb] = cur; x = dx + 1; y = dy - 1
                    push(heap, (ng + sqrt(x * x + y * y) * tie, nb))
        if fn or fw:
            nb = cur + n_ - 1
            if free[nb]:
                ng = gc0 + d2
                if ng < get(nb, inf) - eps:
                    g[nb] = ng; parent[nb] = cur; x = dx - 1; y = dy - 1
                    push(heap, (ng + sqrt(x * x + y * y) * tie, nb))
    return PlanResult("unreachable", expansions=expansions,
                      reason=f"goal {(gr - 1, gc - 1)} is not reachable from {(sr - 1, sc - 1)} "
                             f"through free space")


def _wave(free_bytes: bytes, w2: int, g_idx: int, g: dict, parent: dict, closed: bytearray,
          heap: list, expansions: int, max_expansions: int) -> PlanResult:
    """Finish a search in batches: every open cell in the lowest band of ``f`` at once.

    A search that floods a wide area spends its time on thousands of single
    expansions; here each round expands a whole band of ``WAVE_BAND`` in ``f``
    (open cells are kept in buckets by ``floor(f / WAVE_BAND)``) with a dozen
    numpy calls. Cells of one band can still improve one another, so this is
    label-correcting A*: a cell whose cost drops re-enters the open set, and the
    search ends when the goal's cost is no more than the lower edge of the lowest
    non-empty band. With an admissible heuristic that is optimal — some cell of
    every optimal path sits in the open set with its optimal cost and ``f`` at
    most the optimum. Cells expanded before the hand-over are final (the heap
    phase is plain A* with a consistent heuristic). The cap counts distinct
    cells expanded, as in the heap phase (a re-expansion is not a new cell), and
    is checked band by band: a band that would pass it is not expanded.
    """
    n = len(free_bytes)
    free = np.frombuffer(free_bytes, dtype=np.uint8).astype(bool)
    gr, gc = divmod(g_idx, w2)
    off = np.array([1, -1, w2, -w2, w2 + 1, w2 - 1, -w2 + 1, -w2 - 1])
    side_r = np.array([w2, w2, -w2, -w2])
    side_c = np.array([1, -1, 1, -1])
    step = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])
    cost = np.full(n, np.inf)
    keys = np.fromiter(g.keys(), dtype=np.int64, count=len(g))
    cost[keys] = np.fromiter(g.values(), dtype=np.float64, count=len(g))
    par = np.full(n, -1, dtype=np.int64)
    par[np.fromiter(parent.keys(), dtype=np.int64, count=len(parent))] = \
        np.fromiter(parent.values(), dtype=np.int64, count=len(parent))
    done = np.frombuffer(bytes(closed), dtype=np.uint8).astype(bool)
    mark = np.full(n, -1, dtype=np.int64)        # scratch for de-duplicating without sorting
    entries = np.array(heap, dtype=np.float64).reshape(-1, 2)
    cells = entries[:, 1].astype(np.int64)
    keep = ~done[cells]
    buckets: dict[int, list[np.ndarray]] = {}
    _bucket(buckets, cells[keep], entries[keep, 0], 0)
    while buckets:
        k = min(buckets)
        if cost[g_idx] <= k * WAVE_BAND + 1e-9:
            break
        batch = _distinct(np.concatenate(buckets.pop(k)), mark)
        first_time = batch[~done[batch]]
        if expansions + first_time.size > max_expansions:
            return PlanResult("capped", expansions=expansions,
                              reason=f"A* expansion cap of {max_expansions} reached before the goal")
        expansions += first_time.size
        done[first_time] = True
        nb = batch[:, None] + off
        ok = free[nb]
        ok[:, 4:] &= free[batch[:, None] + side_r] | free[batch[:, None] + side_c]
        rows, dirs = np.nonzero(ok)
        src = batch[rows]
        nb = nb[rows, dirs]
        cand = cost[src] + step[dirs]
        better = cand < cost[nb] - 1e-9
        if not better.any():
            continue
        nb, cand, src = nb[better], cand[better], src[better]
        np.minimum.at(cost, nb, cand)
        won = cand == cost[nb]                      # the cheapest offer (any one of equal ties)
        par[nb[won]] = src[won]
        improved = _distinct(nb[won], mark)
        r, c = np.divmod(improved, w2)
        _bucket(buckets, improved, cost[improved] + np.hypot(r - gr, c - gc) * TIE, k)
    if not np.isfinite(cost[g_idx]):
        return PlanResult("unreachable", expansions=expansions,
                          reason=f"goal {(gr - 1, gc - 1)} is not reachable through free space")
    path = []
    cur = g_idx
    while cur != -1:
        r, c = divmod(int(cur), w2)
        path.append((r - 1, c - 1))
        cur = par[cur]
    path.reverse()
    return PlanResult("ok", path, float(cost[g_idx]), expansions)


def _distinct(cells: np.ndarray, mark: np.ndarray) -> np.ndarray:
    """``cells`` without repeats (first occurrences, in order), in O(n) using the scratch ``mark``."""
    pos = np.arange(cells.size)
    mark[cells] = pos
    return cells[mark[cells] == pos]


def _bucket(buckets: dict, cells: np.ndarray, f: np.ndarray, lowest: int) -> None:
    """File open ``cells`` by ``floor(f / WAVE_BAND)``, never below band ``lowest`` (rounding)."""
    if cells.size == 0:
        return
    ids = np.maximum(np.floor(f / WAVE_BAND).astype(np.int64), lowest)
    lo, hi = int(ids.min()), int(ids.max())
    if lo == hi:
        buckets.setdefault(lo, []).append(cells)
        return
    for b in range(lo, hi + 1):                # new cells span a few bands: f grows by <= sqrt(2)
        part = cells[ids == b]
        if part.size:
            buckets.setdefault(b, []).append(part)


def _walk_back(parent: dict[int, int], cur: int, w2: int) -> list[tuple[int, int]]:
    path = []
    while cur != -1:
        r, c = divmod(cur, w2)
        path.append((r - 1, c - 1))
        cur = parent[cur]
    path.reverse()
    return path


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
