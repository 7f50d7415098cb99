"""A likelihood field: how near any position is to the map's points, as a raster.

Why a field and not the occupancy grid: a scan point that lands 3 cm off a wall
should score almost as well as one on it, and the refinement needs a smooth
surface with a gradient to slide down. Following the Hector / Karto /
Cartographer family, each cell holds the distance ``d`` to the nearest map
point and the likelihood ``exp(-d² / 2σ²)``; a scan pose is scored by the mean
likelihood of its points.

Accuracy: the distance is measured to the map point's *true* position (the mean
of the points in its cell, via the labels of ``cv2.distanceTransformWithLabels``),
not to the cell's centre, so a wall between two cell centres is not snapped
onto either and a match can be accurate to a fraction of a cell.

Refinement reads :meth:`LikelihoodField.closest`: for any position, the
nearest map point, its normal and whether it lies on a line (a wall). Why not
the interpolated distance: the distance is a V across a wall, and a bilinear
interpolation of a V sampled at cell centres has its minimum *at* a cell
centre, which pulls every wall back onto the grid (a bias of up to half a
cell, measured 2-7 cm at 5 cm cells); the residual along the normal,
``n · (q - m)``, is linear across the wall and unbiased (point-to-line, as
ICP does). Normals come from the principal axes of each map point's
neighbours (``scipy.spatial.cKDTree``).

The correlative search reads :meth:`LikelihoodField.bounds`: the likelihood
max-pooled over the square of ``2**h`` cells ahead of each cell, so a
branch-and-bound node standing for those offsets scores at least as well as
any pose under it.

Cell ``(r, c)`` covers ``[x0 + c·res, x0 + (c+1)·res) × [y0 + r·res, y0 + (r+1)·res)``
(rows grow with y, like the navigation grid); values are sampled at cell centres.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy.spatial import cKDTree

#: neighbours (the point included) whose principal axes give a map point's normal
NORMAL_NEIGHBOURS = 7
#: a map point is on a line when its neighbours' minor/major variance ratio is below this
PLANAR_RATIO = 0.1


class LikelihoodField:
    """The distance and likelihood rasters over a map's points (build with :meth:`from_points`)."""

    def __init__(self, distance: np.ndarray, nearest: np.ndarray, points: np.ndarray, normals: np.ndarray,
                 planar: np.ndarray, origin: tuple[float, float], resolution: float, sigma: float) -> None:
        if distance.ndim != 2 or min(distance.shape) < 2 or nearest.shape != distance.shape:
            raise ValueError(f"distance and nearest must be 2-D rasters of one shape, at least 2x2 cells, got "
                             f"{distance.shape} and {nearest.shape}")
        if not (resolution > 0 and sigma > 0):
            raise ValueError(f"resolution and sigma must be > 0, got {resolution}, {sigma}")
        if not (len(points) == len(normals) == len(planar)) or len(points) == 0:
            raise ValueError("points, normals and planar must be non-empty and of one length")
        self.distance = np.ascontiguousarray(distance, dtype=np.float32)
        #: index into ``points`` of each cell's nearest map point
        self.nearest = np.ascontiguousarray(nearest, dtype=np.int32)
        #: the map points (one per occupied cell: the mean of its points), their unit normals, on a line?
        self.points = np.asarray(points, dtype=np.float64)
        self.normals = np.asarray(normals, dtype=np.float64)
        self.planar = np.asarray(planar, dtype=bool)
        self.origin = (float(origin[0]), float(origin[1]))
        self.resolution = float(resolution)
        self.sigma = float(sigma)
        self.likelihood = np.exp(self.distance * self.distance * np.float32(-0.5 / (sigma * sigma)))
        self._bounds: dict[tuple[int, int], np.ndarray] = {}

    @classmethod
    def from_points(cls, points_world: np.ndarray, resolution: float = 0.05, sigma: float = 0.1,
                    margin: float = 1.0, normals: np.ndarray | None = None,
                    planar: np.ndarray | None = None) -> "LikelihoodField":
        """The field over ``points_world`` (N, 2), extending ``margin`` metres past their bounding box.

        ``normals`` (N, 2) and ``planar`` (N,) of the points, when the caller has them (keyframes
        carry theirs), save estimating them here; either sign of a normal will do.
        """
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 2)
        if len(pts) == 0:
            raise ValueError("a likelihood field needs at least one map point, got none")
        if not np.all(np.isfinite(pts)):
            raise ValueError("map points must be finite")
        if not (resolution > 0 and sigma > 0 and margin >= 0):
            raise ValueError(f"resolution and sigma must be > 0 and margin >= 0, got "
                             f"{resolution}, {sigma}, {margin}")
        if (normals is None) != (planar is None):
            raise ValueError("give both normals and planar, or neither")
        pad = int(math.ceil(margin / resolution)) + 1
        lo = np.floor(pts.min(axis=0) / resolution).astype(np.int64) - pad
        hi = np.floor(pts.max(axis=0) / resolution).astype(np.int64) + pad
        width, height = int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1)
        origin = lo * resolution
        cells = np.floor((pts - origin) / resolution).astype(np.int64)
        linear = cells[:, 1] * width + cells[:, 0]
        # occupied cells in raster order, by counting into the raster (no sort: it is O(cells + points))
        counts_all = np.bincount(linear, minlength=width * height)
        occupied = np.flatnonzero(counts_all)
        counts = counts_all[occupied]

        def per_cell_sum(values: np.ndarray) -> np.ndarray:
            return np.bincount(linear, weights=values, minlength=width * height)[occupied]

        means = np.stack([per_cell_sum(pts[:, 0]), per_cell_sum(pts[:, 1])], axis=1) / counts[:, None]
        if normals is None:
            cell_normals, cell_planar = estimate_normals(means, 3.0 * resolution)
        else:
            nrm = np.asarray(normals, dtype=np.float64).reshape(-1, 2)
            flat = np.asarray(planar, dtype=bool).reshape(-1)
            if len(nrm) != len(pts) or len(flat) != len(pts):
                raise ValueError(f"normals and planar must have one row per point ({len(pts)}), got "
                                 f"{len(nrm)} and {len(flat)}")
            # the mean axis of the cell's normals (sign-free: from the summed outer products)
            sxx, sxy, syy = (per_cell_sum(nrm[:, 0] ** 2), per_cell_sum(nrm[:, 0] * nrm[:, 1]),
                             per_cell_sum(nrm[:, 1] ** 2))
            axis = 0.5 * np.arctan2(2 * sxy, sxx - syy)
            cell_normals = np.stack([np.cos(axis), np.sin(axis)], axis=1)
            cell_planar = np.bincount(linear[~flat], minlength=width * height)[occupied] == 0
        free = np.ones((height, width), np.uint8)
        free.reshape(-1)[occupied] = 0
        # labels number the zero (occupied) cells 1..n in raster order, the order of ``occupied``
        _, labels = cv2.distanceTransformWithLabels(free, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
        index = labels - 1
        # the distance to the nearest cell's mean point, in float32 relative to the origin (a few
        # metres at most: float32 resolves them to about a micrometre, at half the memory traffic)
        rel = (means - origin).astype(np.float32)
        dist = np.take(rel[:, 0], index)
        dist -= ((np.arange(width) + 0.5) * resolution).astype(np.float32)[None, :]
        dy = np.take(rel[:, 1], index)
        dy -= ((np.arange(height) + 0.5) * resolution).astype(np.float32)[:, None]
        dist *= dist
        dy *= dy
        dist += dy
        np.sqrt(dist, out=dist)
        return cls(dist, index, means, cell_normals, cell_planar,
                   (float(origin[0]), float(origin[1])), resolution, sigma)

    # -- geometry -----------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns)."""
        return self.distance.shape  # type: ignore[return-value]

    def cell_coords(self, points_world: np.ndarray) -> np.ndarray:
        """Continuous (column, row) coordinates of points: cell ``(r, c)`` spans ``[c, c+1) × [r, r+1)``."""
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 2)
        return (pts - np.asarray(self.origin)) / self.resolution

    # -- reading ------------------------------------------------------------------------
    def bounds(self, levels: int, pad: int) -> np.ndarray:
        """The branch-and-bound rasters of :mod:`.correlative`, ``(levels, H + 2·pad, W + 2·pad)`` float32
        flattened per level (cached): the likelihood with ``pad`` zero cells added on every side (level 0),
        and at level ``h`` each cell the maximum of that over the ``2**h``-square window ahead of it
        (``[r, r + 2**h) × [c, c + 2**h)``), so a node standing for those offsets scores at least as well
        as any pose under it."""
        if levels < 1 or pad < 0:
            raise ValueError(f"need levels >= 1 and pad >= 0, got {levels}, {pad}")
        key = (levels, pad)
        if key not in self._bounds:
            h, w = self.shape
            out = np.zeros((levels, h + 2 * pad, w + 2 * pad), np.float32)
            out[0, pad:pad + h, pad:pad + w] = self.likelihood
            for level in range(1, levels):
                size = 2 ** level
                cv2.dilate(out[0], np.ones((size, size), np.uint8), dst=out[level], anchor=(0, 0))
            self._bounds[key] = out.reshape(levels, -1)
        return self._bounds[key]

    def likelihood_at(self, points_world: np.ndarray) -> np.ndarray:
        """Bilinearly interpolated likelihood (0..1) at each point (the border's outside the raster)."""
        h, w = self.likelihood.shape
        uv = self.cell_coords(points_world) - 0.5        # relative to cell centres
        u = np.clip(uv[:, 0], 0.0, w - 1.000001)
        v = np.clip(uv[:, 1], 0.0, h - 1.000001)
        c0, r0 = u.astype(np.int64), v.astype(np.int64)
        fu, fv = u - c0, v - r0
        lk = self.likelihood
        return ((1 - fv) * ((1 - fu) * lk[r0, c0] + fu * lk[r0, c0 + 1])
                + fv * ((1 - fu) * lk[r0 + 1, c0] + fu * lk[r0 + 1, c0 + 1]))

    def closest(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each position: the nearest map point (N, 2), its unit normal (N, 2), and whether it lies
        on a line (N,) — looked up in the position's cell (the border cell's outside the raster)."""
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 2)
        idx = self.nearest_index(pts[:, 0], pts[:, 1])
        return self.points[idx], self.normals[idx], self.planar[idx]

    def nearest_index(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """For positions given as coordinate arrays: the index into :attr:`points` of each one's nearest
        map point, looked up in its cell (the border cell's outside the raster)."""
        h, w = self.nearest.shape
        col = np.floor((x - self.origin[0]) * (1.0 / self.resolution)).astype(np.int64)
        row = np.floor((y - self.origin[1]) * (1.0 / self.resolution)).astype(np.int64)
        np.clip(col, 0, w - 1, out=col)
        np.clip(row, 0, h - 1, out=row)
        return self.nearest.ravel()[row * w + col]

    def score(self, points_world: np.ndarray) -> float:
        """Mean likelihood of the points, 0..1 (0 for no points)."""
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 2)
        if len(pts) == 0:
            return 0.0
        return float(self.likelihood_at(pts).mean())


def estimate_normals(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (minor principal axis of each point's neighbours within ``radius``) and whether
    the neighbourhood is a line (minor/major variance below :data:`PLANAR_RATIO`, 3+ neighbours)."""
    n = len(points)
    k = min(NORMAL_NEIGHBOURS, n)
    dist, idx = cKDTree(points).query(points, k=k, distance_upper_bound=radius)
    dist, idx = dist.reshape(n, k), idx.reshape(n, k)
    valid = np.isfinite(dist)
    nb = points[np.minimum(idx, n - 1)]
    count = valid.sum(axis=1)
    mean = (nb * valid[..., None]).sum(axis=1) / count[:, None]
    d = (nb - mean[:, None, :]) * valid[..., None]
    a = np.einsum("ij,ij->i", d[..., 0], d[..., 0])
    b = np.einsum("ij,ij->i", d[..., 0], d[..., 1])
    c = np.einsum("ij,ij->i", d[..., 1], d[..., 1])
    major = 0.5 * np.arctan2(2 * b, a - c)                  # direction of the largest spread
    normals = np.stack([-np.sin(major), np.cos(major)], axis=1)
    half, root = (a + c) / 2, np.hypot((a - c) / 2, b)
    lo, hi = half - root, half + root
    planar = (count >= 3) & (lo < PLANAR_RATIO * np.maximum(hi, 1e-18))
    return normals, planar
