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

Coarse-to-fine search reads :meth:`LikelihoodField.pooled` rasters: the
likelihood max-pooled over ever larger squares, so a coarse candidate scores at
least about as well as the best fine candidate it stands for.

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
        self._pooled: dict[int, np.ndarray] = {0: self.likelihood}
        self._padded: dict[tuple[int, int], np.ndarray] = {}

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
        occupied, inverse, counts = np.unique(linear, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        n = len(occupied)

        def per_cell_sum(values: np.ndarray) -> np.ndarray:
            return np.bincount(inverse, weights=values, minlength=n)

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
            cell_planar = per_cell_sum((~flat).astype(np.float64)) == 0
        free = np.ones((height, width), np.uint8)
        free.reshape(-1)[occupied] = 0
        # labels number the zero (occupied) cells 1..n in raster order, which is np.unique's order
        _, labels = cv2.distanceTransformWithLabels(free, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
        index = labels - 1
        nearest = means[index]                                          # (H, W, 2)
        cx = origin[0] + (np.arange(width) + 0.5) * resolution
        cy = origin[1] + (np.arange(height) + 0.5) * resolution
        dist = np.hypot(cx[None, :] - nearest[..., 0], cy[:, None] - nearest[..., 1])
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
    def pooled(self, level: int) -> np.ndarray:
        """The likelihood max-pooled over squares of ``2**level + 1`` cells (level 0: the field itself)."""
        if level < 0:
            raise ValueError(f"level must be >= 0, got {level}")
        if level not in self._pooled:
            size = 2 ** level + 1
            self._pooled[level] = cv2.dilate(self.likelihood, np.ones((size, size), np.uint8))
        return self._pooled[level]

    def padded(self, level: int, pad: int) -> np.ndarray:
        """:meth:`pooled` with ``2 * pad`` zero cells added on every side (cached), for lookups
        that shift by up to ``pad`` cells from a position clamped to ``pad`` cells outside the raster."""
        key = (level, pad)
        if key not in self._padded:
            self._padded[key] = np.pad(self.pooled(level), 2 * pad)
        return self._padded[key]

    def lookup(self, raster: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """``raster[rows, cols]`` for integer cell indices, clamped to the border (where the field is ~0)."""
        h, w = raster.shape
        return raster[np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1)]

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
        cr = np.floor(self.cell_coords(points_world)).astype(np.int64)
        idx = self.lookup(self.nearest, cr[:, 0], cr[:, 1])
        return self.points[idx], self.normals[idx], self.planar[idx]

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
