"""Grid line traversal: OpenCV's 8-connected Bresenham line, drawn in bulk, and its exact replica.

Every cell a ray crosses is found with the 8-connected Bresenham rule exactly
as OpenCV draws it (``cv2.line`` / ``cv2.polylines`` with ``LINE_8``): iterate
from the left end to the right end, one step along the major axis per cell,
with the integer error term of OpenCV's ``LineIterator``; both ends are
included. :func:`draw_segments` hands all of a frame's segments to one
``cv2.polylines`` call, so the traversal runs in C with no Python loop per ray
or per cell; :func:`bresenham` is the same rule in plain Python, one cell at a
time — the reference the tests and ``bench/nav_grid.py`` hold the bulk form to.
Segments must lie inside the grid (see :func:`clip_segments`): OpenCV clips
lines that leave the image with its own integer rule, which we never rely on.
"""

from __future__ import annotations

import cv2
import numpy as np


def bresenham(r0: int, c0: int, r1: int, c1: int) -> list[tuple[int, int]]:
    """Cells (row, col) of the line, both ends included, exactly as ``cv2.line`` (LINE_8) sets them."""
    x0, y0, x1, y1 = c0, r0, c1, r1
    if x1 < x0:                      # OpenCV iterates left to right
        x0, y0, x1, y1 = x1, y1, x0, y0
    dx, dy = x1 - x0, y1 - y0
    sx, sy = 1, 1
    if dy < 0:
        dy, sy = -dy, -1
    vert = dy > dx
    if vert:
        dx, dy = dy, dx
    err = dx - (dy + dy)
    plus, minus = dx + dx, -(dy + dy)
    cells = []
    x, y = x0, y0
    for _ in range(dx + 1):
        cells.append((y, x))
        if err < 0:                  # step along both axes
            err += minus + plus
            x += sx
            y += sy
        else:                        # step along the major axis only
            err += minus
            if vert:
                y += sy
            else:
                x += sx
    return cells


def draw_segments(mask: np.ndarray, r0: np.ndarray, c0: np.ndarray, r1: np.ndarray, c1: np.ndarray,
                  value: int = 1) -> None:
    """Set ``mask`` (uint8, rows × cols) to ``value`` on every cell of every segment, in one C call."""
    if r0.size == 0:
        return
    pts = np.empty((r0.size, 2, 2), dtype=np.int32)
    pts[:, 0, 0], pts[:, 0, 1] = c0, r0
    pts[:, 1, 0], pts[:, 1, 1] = c1, r1
    cv2.polylines(mask, pts, False, value, 1, cv2.LINE_8)


def clip_segments(ar, ac, br, bc, n: int):
    """Clip segments given in fractional cell coordinates to the grid ``[0, n)²`` (Liang–Barsky).

    Returns ``(ok, ar, ac, br, bc)`` with the clipped ends; ``ok`` is False for
    segments wholly outside. Elementwise float64 in a fixed order, so
    :func:`clip_segment` gives bit-identical results one segment at a time.
    """
    ar, ac, br, bc = (np.asarray(v, dtype=np.float64) for v in (ar, ac, br, bc))
    t0 = np.zeros_like(ar)
    t1 = np.ones_like(ar)
    ok = np.ones(ar.shape, dtype=bool)
    hi = float(n)
    for a, b in ((ar, br), (ac, bc)):
        p = b - a
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (0.0 - a) / p
            tb = (hi - a) / p
        lo_t = np.where(p > 0, ta, tb)
        hi_t = np.where(p > 0, tb, ta)
        flat = p == 0
        ok &= ~flat | ((a >= 0.0) & (a < hi))
        t0 = np.where(flat, t0, np.maximum(t0, lo_t))
        t1 = np.where(flat, t1, np.minimum(t1, hi_t))
    ok &= t0 <= t1
    pr, pc = br - ar, bc - ac
    return ok, ar + t0 * pr, ac + t0 * pc, ar + t1 * pr, ac + t1 * pc


def clip_segment(ar: float, ac: float, br: float, bc: float, n: int):
    """One segment through the same arithmetic as :func:`clip_segments`; None when wholly outside."""
    t0, t1 = 0.0, 1.0
    hi = float(n)
    for a, b in ((ar, br), (ac, bc)):
        p = b - a
        if p == 0:
            if not (a >= 0.0 and a < hi):
                return None
            continue
        ta = (0.0 - a) / p
        tb = (hi - a) / p
        lo_t, hi_t = (ta, tb) if p > 0 else (tb, ta)
        t0 = max(t0, lo_t)
        t1 = min(t1, hi_t)
    if not t0 <= t1:
        return None
    pr, pc = br - ar, bc - ac
    return ar + t0 * pr, ac + t0 * pc, ar + t1 * pr, ac + t1 * pc


def to_cells(r, c, n: int):
    """Fractional cell coordinates → integer cells, clamped into the grid (a clipped end may land on ``n``)."""
    return (np.minimum(np.floor(r), n - 1).astype(np.int64), np.minimum(np.floor(c), n - 1).astype(np.int64))


def line_of_sight(blocked: np.ndarray, r0: int, c0: int, r1: int, c1: int) -> bool:
    """True when no cell of the line from ``(r0, c0)`` to ``(r1, c1)``, ends included, is blocked."""
    return not any(blocked[r, c] for r, c in bresenham(r0, c0, r1, c1))
