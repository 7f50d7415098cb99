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

Why a hand-tuned heapq loop and not numpy: A* is one expansion at a time, each
depending on the last; a vectorised wavefront (one numpy step per cost level)
needs as many steps as the path has cells, ~300–600 numpy rounds for a 300 × 300
grid, which is slower than this loop on open grids where A* expands little
more than the path. The loop below keeps per-neighbour work to a few byte and
dict look-ups: free space is a padded ``bytes`` object (no bounds checks), and
the cost-so-far and parent maps are dicts holding only the cells touched.
``bench/nav_astar.py`` measures it against tcod's compiled A*.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from .lines import line_of_sight

SQRT2 = math.sqrt(2.0)

#: (d_row, d_col, cost); the side cells of a diagonal are (d_row, 0) and (0, d_col)
_MOVES = ((0, 1, 1.0), (1, 0, 1.0), (0, -1, 1.0), (-1, 0, 1.0),
          (1, 1, SQRT2), (1, -1, SQRT2), (-1, 1, SQRT2), (-1, -1, SQRT2))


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
    free = padded.tobytes()
    moves = tuple((dr, dc, dr * w2 + dc, cost, dr * w2 if dr and dc else 0, dc if dr and dc else 0)
                  for dr, dc, cost in _MOVES)

    sr, sc = start[0] + 1, start[1] + 1
    gr, gc = goal[0] + 1, goal[1] + 1
    s_idx, g_idx = sr * w2 + sc, gr * w2 + gc
    sqrt = math.sqrt
    push, pop = heapq.heappush, heapq.heappop
    inf = math.inf
    g = {s_idx: 0.0}
    parent = {s_idx: -1}
    closed: set[int] = set()
    heap = [(sqrt((sr - gr) ** 2 + (sc - gc) ** 2), 0.0, s_idx)]
    expansions = 0
    while heap:
        _f, neg_g, cur = pop(heap)
        if cur in closed:
            continue
        if cur == g_idx:
            return PlanResult("ok", _walk_back(parent, cur, w2), g[cur], expansions)
        if expansions >= max_expansions:
            return PlanResult("capped", expansions=expansions,
                              reason=f"A* expansion cap of {max_expansions} reached before the goal")
        closed.add(cur)
        expansions += 1
        gcur = -neg_g
        r, c = divmod(cur, w2)
        dy0, dx0 = r - gr, c - gc
        for dr, dc, off, cost, side_r, side_c in moves:
            nb = cur + off
            if not free[nb]:
                continue
            if side_r and not (free[cur + side_r] or free[cur + side_c]):
                continue
            ng = gcur + cost
            if ng + 1e-9 < g.get(nb, inf):
                g[nb] = ng
                parent[nb] = cur
                dy, dx = dy0 + dr, dx0 + dc
                push(heap, (ng + sqrt(dy * dy + dx * dx), -ng, nb))
    return PlanResult("unreachable", expansions=expansions,
                      reason=f"goal {tuple(goal)} is not reachable from {tuple(start)} through free space")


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
