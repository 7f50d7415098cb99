#!/usr/bin/env python3
"""A* on 300 × 300 grids (open, cluttered, maze): fetchd against tcod's compiled pathfinders.

Each case is one query on one grid, timed from a boolean obstacle mask to a
path (each implementation's setup included), best of ``--repeat``. fetchd's
search is compiled by numba; it is warmed up first, so the table is the steady
state, and the one-off cost of the first plan in a process is measured apart,
in fresh interpreters: with an empty numba cache (compile, then write the
cache) and again with that cache (load). Peers, in the same run, on the same
grids:

* ``tcod.path.Pathfinder`` over a ``SimpleGraph`` — optimal, integer costs
  800 000 and 1 131 371 (√2 to 1.3e-7; larger overflow its int32 distances on
  the maze), octile heuristic (tighter than our mandated Euclidean
  one, so it expands fewer cells); the equal-cost reference;
* ``tcod.path.AStar`` — float costs with diagonal √2 and the same Euclidean
  heuristic as ours, but it stops when the goal is first *generated*, so its
  path can be longer than optimal (flagged ``subopt``).

Both tcod searches let diagonals squeeze between corner-touching obstacles,
which fetchd forbids; the grids are made free of such pinches so the rules
coincide. pyastar2d is not a peer: it charges a diagonal step the same as a
cardinal one, so its optimum is a different path. Figures: milliseconds, cost
(cells), fetchd's expansions, and fetchd ÷ peer (goal: within 2× of
``tcod.Pathfinder``, the optimal peer).

    .venv/bin/python bench/nav_astar.py [--repeat 5] [--no-compile-times]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from fetchd.navigation.astar import SQRT2, path_cost, plan, warm_up

N = 300


def remove_pinches(blocked: np.ndarray) -> np.ndarray:
    """Block cells until no 2×2 window holds two obstacles touching only at their corners."""
    b = blocked.copy()
    while True:
        tl, tr, bl, br = b[:-1, :-1], b[:-1, 1:], b[1:, :-1], b[1:, 1:]
        pinch = (tr & bl & ~tl & ~br) | (tl & br & ~tr & ~bl)
        if not pinch.any():
            return b
        r, c = np.nonzero(pinch)
        b[r, c] = True                      # fill the window's top-left cell


def open_grid() -> np.ndarray:
    return np.zeros((N, N), dtype=bool)


def cluttered_grid(seed: int = 7) -> np.ndarray:
    """Furniture-like clutter: 180 rectangles of 3–16 cells (15–80 cm), about a quarter of the area."""
    rng = np.random.default_rng(seed)
    b = np.zeros((N, N), dtype=bool)
    for _ in range(180):
        r, c = rng.integers(0, N, 2)
        b[r:r + rng.integers(3, 17), c:c + rng.integers(3, 17)] = True
    b[:12, :12] = b[-12:, -12:] = False
    return remove_pinches(b)


def maze_grid(seed: int = 3, pitch: int = 10, wall: int = 2) -> np.ndarray:
    """A depth-first maze of corridors ``pitch - wall`` cells wide (40 cm at 5 cm cells)."""
    rng = np.random.default_rng(seed)
    m = N // pitch
    b = np.ones((N, N), dtype=bool)
    seen = np.zeros((m, m), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True

    def carve(i0, j0, i1, j1):
        r0, c0 = min(i0, i1) * pitch + wall, min(j0, j1) * pitch + wall
        r1, c1 = max(i0, i1) * pitch + pitch, max(j0, j1) * pitch + pitch
        b[r0:r1, c0:c1] = False

    carve(0, 0, 0, 0)
    while stack:
        i, j = stack[-1]
        nbrs = [(i + di, j + dj) for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= i + di < m and 0 <= j + dj < m and not seen[i + di, j + dj]]
        if not nbrs:
            stack.pop()
            continue
        ni, nj = nbrs[int(rng.integers(len(nbrs)))]
        seen[ni, nj] = True
        carve(i, j, ni, nj)
        stack.append((ni, nj))
    return remove_pinches(b)


def cases():
    o, c, m = open_grid(), cluttered_grid(), maze_grid()
    return [("open", "corner to corner", o, (0, 0), (N - 1, N - 1)),
            ("open", "off-diagonal", o, (10, 20), (280, 200)),
            ("cluttered", "corner to corner", c, (2, 2), (N - 3, N - 3)),
            ("cluttered", "off-diagonal", c, (5, 150), (290, 40)),
            ("maze", "corner to corner", m, (5, 5), (N - 6, N - 6)),
            ("maze", "across", m, (5, N - 6), (N - 6, 5))]


def best_of(fn, repeat):
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3, out


def run(repeat: int) -> list[dict]:
    import tcod
    warm_up()                                   # numba's compile (or cache load) is not timed here
    rows = []
    for grid_name, query, blocked, s, g in cases():
        def ours():
            return plan(blocked, s, g, max_expansions=50000)

        def pathfinder():
            cost = (~blocked).astype(np.int32)
            graph = tcod.path.SimpleGraph(cost=cost, cardinal=800_000, diagonal=1_131_371)
            pf = tcod.path.Pathfinder(graph)
            pf.add_root(s)
            return [tuple(p) for p in pf.path_to(g).tolist()]

        def legacy():
            astar = tcod.path.AStar((~blocked).astype(np.float32), diagonal=SQRT2)
            return [s] + [(y, x) for x, y in astar.get_path(s[1], s[0], g[1], g[0])]

        t_ours, r = best_of(ours, repeat)
        t_pf, p_pf = best_of(pathfinder, repeat)
        t_leg, p_leg = best_of(legacy, repeat)
        if not r.ok:
            raise SystemExit(f"{grid_name} {query}: fetchd failed: {r.reason}")
        c_pf, c_leg = path_cost(p_pf), path_cost(p_leg)
        if abs(c_pf - r.cost) > 1e-6:
            raise SystemExit(f"{grid_name} {query}: path costs differ: fetchd {r.cost:.6f}, tcod {c_pf:.6f}")
        rows.append({"grid": grid_name, "query": query, "ours_ms": t_ours,
                     "pf_ms": t_pf, "legacy_ms": t_leg,
                     "cost": r.cost, "legacy_cost": c_leg, "expansions": r.expansions,
                     "free": int((~blocked).sum())})
    return rows


FIRST_PLAN = """
import json, time
t0 = time.perf_counter()
from fetchd.navigation import astar
t1 = time.perf_counter()
import numba
t2 = time.perf_counter()
astar.warm_up()
t3 = time.perf_counter()
print(json.dumps({"import_astar": t1 - t0, "import_numba": t2 - t1, "first_plan": t3 - t2}))
"""


def compile_times() -> dict[str, dict]:
    """The first plan in a fresh interpreter: with an empty numba cache, then with the one it wrote."""
    out = {}
    with tempfile.TemporaryDirectory(prefix="nav_astar_numba_") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("empty cache (compile)", "warm cache (load)"):
            done = subprocess.run([sys.executable, "-c", FIRST_PLAN], env=env, check=True,
                                  capture_output=True, text=True)
            out[label] = json.loads(done.stdout.strip().splitlines()[-1])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-compile-times", action="store_true",
                    help="skip timing the first plan in fresh interpreters")
    args = ap.parse_args(argv)
    rows = run(args.repeat)
    print(f"A* on {N}x{N} grids, best of {args.repeat} (numba warmed up); "
          f"equal path cost checked against tcod.Pathfinder")
    print(f"{'grid':10} {'query':17} {'fetchd':>8} {'tcod.PF':>8} {'tcod.AStar':>10} "
          f"{'cost':>9} {'expanded':>8} {'vs PF':>6} {'vs AStar':>8}")
    for r in rows:
        flag = "" if abs(r["legacy_cost"] - r["cost"]) < 1e-4 else f"  (AStar subopt: {r['legacy_cost']:.2f})"
        print(f"{r['grid']:10} {r['query']:17} {r['ours_ms']:7.2f}ms "
              f"{r['pf_ms']:7.2f}ms {r['legacy_ms']:9.2f}ms "
              f"{r['cost']:9.2f} {r['expansions']:8d} {r['ours_ms'] / r['pf_ms']:5.1f}x "
              f"{r['ours_ms'] / r['legacy_ms']:7.1f}x{flag}")
    if not args.no_compile_times:
        print("\nfirst plan in a fresh process (import fetchd.navigation.astar does not import numba):")
        for label, t in compile_times().items():
            print(f"  {label:22} import astar {t['import_astar'] * 1e3:5.0f} ms, import numba "
                  f"{t['import_numba'] * 1e3:5.0f} ms, first plan {t['first_plan'] * 1e3:6.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
