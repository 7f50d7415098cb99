"""The correlative search's kernels: exact branch-and-bound, and the exhaustive search it must equal.

Why branch and bound: the search scores a scan at every pose of a lattice
(heading steps × whole-cell offsets) around the odometry prediction and keeps
the best. Scoring all of them (the exhaustive search) costs the lattice size
times the points, about a million lookups for a keyframe and tens of millions
for a loop closure. Following Cartographer's fast correlative scan matcher
(after Olson's multi-resolution matching), a node of height ``h`` stands for
the ``2**h × 2**h`` offsets ``[i, i + 2**h) × [j, j + 2**h)`` at one heading,
and is scored on a raster holding, in each cell, the maximum of the field over
the ``2**h``-square window ahead of it: no pose under the node can score more
than the node. A depth-first search that always descends into the best child
first finds a good leaf early, and every node scoring below the best leaf so
far is dropped with everything under it. The result is *exactly* the
exhaustive search's (same lattice, same scores, ties to the lowest lattice
index), at a tenth (a keyframe's window) to a fortieth (a loop closure's) of
its lookups; ``bench/localisation.py`` runs both.

Why numba: a branch-and-bound visits nodes one at a time, which numpy cannot
batch; compiled, both kernels run without the GIL (``nogil``), so a keyframe's
search in the navigator's thread does not hold up the control loop or the
simulator. Compiled on first use, or loaded from numba's on-disk cache
(call :func:`warm_up` at start-up, before the robot moves).

Conventions shared with :mod:`.matcher`: ``bounds`` is ``(levels, Hp, Wp)``
float32 (level 0 the padded likelihood itself), flattened per level; ``base``
is ``(angles, N)`` int64, each point's flat index into a level at offset
(0, 0); offset ``(i, j)`` (columns, rows) adds ``j·Wp + i``; both lie in
``[-reach, reach]``. A lattice index is ``(a·(2·reach+1) + i + reach)·(2·reach+1) + j + reach``.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

log = logging.getLogger(__name__)


def _landscape(raster, wp, base, reach):
    """Every lattice pose scored on ``raster`` (flat): the summed scores, (headings, columns, rows), in
    lattice order (the exhaustive search is its argmax)."""
    side = 2 * reach + 1
    out = np.empty((base.shape[0], side, side), np.float64)
    for a in range(base.shape[0]):
        base_a = base[a]
        for i in range(-reach, reach + 1):
            for j in range(-reach, reach + 1):
                shift = j * wp + i
                s = 0.0
                for p in range(base_a.shape[0]):
                    s += raster[base_a[p] + shift]
                out[a, i + reach, j + reach] = s
    return out


def _branch_and_bound(bounds, wp, base, reach, top):
    """The best lattice pose by depth-first branch and bound over ``bounds`` (levels, S) flat;
    ``(best lattice index, its summed score, nodes scored)``."""
    side = 2 * reach + 1
    step = 1 << top
    n_root = ((2 * reach) // step + 1) ** 2 * base.shape[0]
    cap = n_root + 4 * (top + 1)
    st_a = np.empty(cap, np.int64)
    st_i = np.empty(cap, np.int64)
    st_j = np.empty(cap, np.int64)
    st_h = np.empty(cap, np.int64)
    st_s = np.empty(cap, np.float64)
    # the roots: every heading x the coarsest offsets, pushed worst first so the best pops first
    r_a = np.empty(n_root, np.int64)
    r_i = np.empty(n_root, np.int64)
    r_j = np.empty(n_root, np.int64)
    r_s = np.empty(n_root, np.float64)
    k = 0
    raster = bounds[top]
    for a in range(base.shape[0]):
        for i in range(-reach, reach + 1, step):
            for j in range(-reach, reach + 1, step):
                r_a[k], r_i[k], r_j[k] = a, i, j
                shift = j * wp + i
                total = 0.0
                for p in range(base.shape[1]):
                    total += raster[base[a, p] + shift]
                r_s[k] = total
                k += 1
    order = np.argsort(r_s, kind="mergesort")
    n = 0
    for k in range(n_root):
        o = order[k]
        st_a[n], st_i[n], st_j[n], st_h[n], st_s[n] = r_a[o], r_i[o], r_j[o], top, r_s[o]
        n += 1
    scored = n_root
    best = -1.0
    best_key = -1
    c_i = np.empty(4, np.int64)
    c_j = np.empty(4, np.int64)
    c_s = np.empty(4, np.float64)
    while n > 0:
        n -= 1
        a, i, j, h, s = st_a[n], st_i[n], st_j[n], st_h[n], st_s[n]
        if s < best:
            continue                      # nothing under this node can beat the best leaf
        if h == 0:
            key = (a * side + i + reach) * side + j + reach
            if s > best or key < best_key:
                best = s
                best_key = key
            continue
        half = 1 << (h - 1)
        raster = bounds[h - 1]
        m = 0
        for di in range(2):
            ci = i + di * half
            if ci > reach:
                continue
            for dj in range(2):
                cj = j + dj * half
                if cj > reach:
                    continue
                c_i[m], c_j[m] = ci, cj
                shift = cj * wp + ci
                total = 0.0
                for p in range(base.shape[1]):
                    total += raster[base[a, p] + shift]
                c_s[m] = total
                m += 1
        scored += m
        # push worst first (insertion sort of at most four), so the best child is searched first
        for p in range(1, m):
            q = p
            while q > 0 and c_s[q - 1] > c_s[q]:
                c_s[q - 1], c_s[q] = c_s[q], c_s[q - 1]
                c_i[q - 1], c_i[q] = c_i[q], c_i[q - 1]
                c_j[q - 1], c_j[q] = c_j[q], c_j[q - 1]
                q -= 1
        for p in range(m):
            if c_s[p] >= best:
                st_a[n], st_i[n], st_j[n], st_h[n], st_s[n] = a, c_i[p], c_j[p], h - 1, c_s[p]
                n += 1
    return best_key, best, scored


_kernels = None
_lock = threading.Lock()


def _compiled():
    """``(landscape, branch_and_bound)`` compiled by ``numba.njit(cache=True, nogil=True)``, on first use
    (numba is imported here, not at module import: it adds about 0.2 s). Without a writable cache
    directory they are compiled in every process instead (logged)."""
    global _kernels
    if _kernels is None:
        with _lock:
            if _kernels is None:
                import numba
                try:
                    kernels = (numba.njit(cache=True, nogil=True)(_landscape),
                               numba.njit(cache=True, nogil=True)(_branch_and_bound))
                except RuntimeError as e:        # "cannot cache function ...: no locator available"
                    log.warning("scan matching compiled without numba's cache (%s); set NUMBA_CACHE_DIR "
                                "to a writable directory to keep it between runs", e)
                    kernels = (numba.njit(nogil=True)(_landscape), numba.njit(nogil=True)(_branch_and_bound))
                _kernels = kernels
    return _kernels


def _check(bounds: np.ndarray, wp: int, base: np.ndarray, reach: int) -> None:
    """Shapes, types, and that no offset of any level reads outside ``bounds`` (the kernels do not
    check their indices)."""
    if bounds.ndim != 2 or bounds.dtype != np.float32 or base.ndim != 2 or base.dtype != np.int64:
        raise ValueError(f"bounds must be (levels, cells) float32 and base (angles, points) int64, got "
                         f"{bounds.shape} {bounds.dtype} and {base.shape} {base.dtype}")
    if reach < 0 or base.shape[0] == 0 or base.shape[1] == 0:
        raise ValueError(f"need reach >= 0 and at least one heading and point, got reach {reach}, "
                         f"base {base.shape}")
    ahead = reach + 2 ** (len(bounds) - 1) - 1             # the farthest a node's window reaches
    lo, hi = int(base.min()) - reach * (wp + 1), int(base.max()) + ahead * (wp + 1)
    if wp < 1 or lo < 0 or hi >= bounds.shape[1]:
        raise ValueError(f"offsets up to {reach} cells (row stride {wp}) read cells {lo}..{hi}, outside the "
                         f"{bounds.shape[1]} of bounds: pad the raster")


def exhaustive(bounds: np.ndarray, wp: int, base: np.ndarray, reach: int) -> tuple[int, float, int]:
    """The best lattice pose by scoring every one on ``bounds[0]``: ``(lattice index, mean score, poses
    scored)``. The reference the branch-and-bound must equal (ties to the lowest lattice index: the
    surface is laid out in lattice order)."""
    surface = landscape(bounds, wp, base, reach)
    key = int(np.argmax(surface))
    return key, float(surface.flat[key]), surface.size


def branch_and_bound(bounds: np.ndarray, wp: int, base: np.ndarray, reach: int) -> tuple[int, float, int]:
    """The best lattice pose, as :func:`exhaustive` finds it, by branch and bound over the
    ``len(bounds)`` levels: ``(lattice index, mean score, nodes scored)``."""
    _check(bounds, wp, base, reach)
    key, total, scored = _compiled()[1](bounds, int(wp), base, int(reach), len(bounds) - 1)
    return int(key), float(total) / base.shape[1], int(scored)


def landscape(bounds: np.ndarray, wp: int, base: np.ndarray, reach: int) -> np.ndarray:
    """The mean score of every lattice pose on ``bounds[0]``, shaped (headings, column offsets, row
    offsets), offset index ``k`` meaning offset ``k - reach``: the whole score surface, for how
    ambiguous the best is (the exhaustive search's work, without its running maximum)."""
    _check(bounds, wp, base, reach)
    return _compiled()[0](bounds[0], int(wp), base, int(reach)) / base.shape[1]


def unravel(key: int, reach: int) -> tuple[int, int, int]:
    """A lattice index as ``(heading index, column offset, row offset)``, offsets in [-reach, reach]."""
    side = 2 * reach + 1
    a, rest = divmod(int(key), side * side)
    i, j = divmod(rest, side)
    return a, i - reach, j - reach


def warm_up() -> float:
    """Compile both kernels (or load them from numba's cache) on a tiny problem; seconds taken."""
    t0 = time.perf_counter()
    bounds = np.zeros((2, 25), np.float32)
    bounds[0, 12] = 1.0
    bounds[1] = 1.0                      # a valid (if loose) bound for every node
    base = np.full((1, 1), 12, np.int64)
    if exhaustive(bounds, 5, base, 1)[0] != lattice_index(0, 0, 0, 1) or \
            branch_and_bound(bounds, 5, base, 1)[0] != lattice_index(0, 0, 0, 1) or \
            landscape(bounds, 5, base, 1)[0, 1, 1] != 1.0:
        raise RuntimeError("scan matching warm-up found the wrong pose")
    return time.perf_counter() - t0


def lattice_index(a: int, i: int, j: int, reach: int) -> int:
    """The lattice index of heading ``a`` and offsets ``(i, j)`` (the inverse of :func:`unravel`)."""
    side = 2 * reach + 1
    return (a * side + i + reach) * side + j + reach
