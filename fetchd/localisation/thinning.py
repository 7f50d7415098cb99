"""Thinning a point set to one point per grid square, keeping sub-cell accuracy.

Why: a scan from a 640-column depth band holds hundreds of points crowded near
the camera, and the union of twenty keyframes thousands; matching cost grows
with the count while the information does not. Each square of ``voxel`` metres
keeps the *mean* of its points (not the square's centre), so a wall at
y = 2.013 stays at 2.013 instead of snapping to the grid, which is what keeps
matches accurate to well under a cell.
"""

from __future__ import annotations

import numpy as np


def thin(points: np.ndarray, voxel: float, max_points: int | None = None) -> np.ndarray:
    """One point (the mean) per occupied ``voxel`` square, then at most ``max_points`` evenly chosen.

    The order is deterministic (by square), so the same input always thins the same way.
    """
    if voxel <= 0:
        raise ValueError(f"voxel must be > 0 m, got {voxel}")
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros((0, 2))
    cells = np.floor(pts / voxel).astype(np.int64)
    cells -= cells.min(axis=0)
    key = cells[:, 0] * (int(cells[:, 1].max()) + 1) + cells[:, 1]     # one int per square
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    out = np.stack([np.bincount(inverse, weights=pts[:, 0], minlength=len(counts)),
                    np.bincount(inverse, weights=pts[:, 1], minlength=len(counts))], axis=1)
    out /= counts[:, None]
    if max_points is not None and len(out) > max_points:
        keep = np.linspace(0, len(out) - 1, max_points).round().astype(np.int64)
        out = out[keep]
    return out
