"""Grid line traversal: a Bresenham-equivalent rule, vectorised over many lines.

The cells of a line from ``(r0, c0)`` to ``(r1, c1)`` are, for
``n = max(|r1 - r0|, |c1 - c0|)`` and ``k = 0 .. n - 1``::

    r = r0 + floor((2 k (r1 - r0) + n) / (2 n))      c likewise

that is, the nearest cell to the exact line at each step of the major axis, the
set Bresenham's algorithm produces (rounding halves up). The end cell is
*excluded*: a ray frees the cells before its hit, never the hit itself. The rule
is pure integer arithmetic, so the vectorised traversal here and a per-ray Python
loop produce exactly the same cells (the grid benchmark relies on that).
"""

from __future__ import annotations

import numpy as np


def line_cells_scalar(r0: int, c0: int, r1: int, c1: int) -> list[tuple[int, int]]:
    """The cells of one line, end excluded: the reference the vectorised form must equal."""
    dr, dc = r1 - r0, c1 - c0
    n = max(abs(dr), abs(dc))
    return [(r0 + (2 * k * dr + n) // (2 * n), c0 + (2 * k * dc + n) // (2 * n)) for k in range(n)]


def line_cells(r0: np.ndarray, c0: np.ndarray, r1: np.ndarray, c1: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells of many lines at once, end cells excluded.

    Returns ``(rows, cols, line_index)``, concatenated line by line in order, so
    ``line_index[i]`` says which input line produced cell ``i``. No Python loop
    runs per line or per cell: the step index ``k`` of every cell comes from one
    ``repeat`` of the per-line lengths.
    """
    r0 = np.asarray(r0, dtype=np.int64)
    c0 = np.asarray(c0, dtype=np.int64)
    dr = np.asarray(r1, dtype=np.int64) - r0
    dc = np.asarray(c1, dtype=np.int64) - c0
    n = np.maximum(np.abs(dr), np.abs(dc))
    total = int(n.sum())
    if total == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    line = np.repeat(np.arange(n.size, dtype=np.int64), n)
    starts = np.cumsum(n) - n
    k = np.arange(total, dtype=np.int64) - starts[line]
    nl = n[line]
    rows = r0[line] + (2 * k * dr[line] + nl) // (2 * nl)
    cols = c0[line] + (2 * k * dc[line] + nl) // (2 * nl)
    return rows, cols, line


def line_of_sight(blocked: np.ndarray, r0: int, c0: int, r1: int, c1: int) -> bool:
    """True when no cell on the line from ``(r0, c0)`` to ``(r1, c1)``, both ends included, is blocked."""
    if blocked[r1, c1]:
        return False
    rows, cols, _ = line_cells(np.array([r0]), np.array([c0]), np.array([r1]), np.array([c1]))
    return not bool(blocked[rows, cols].any())
