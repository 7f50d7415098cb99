"""Remove the support and keep the object's points: grid-hash Euclidean clustering in numpy.

Why a grid and not DBSCAN on points: a crop holds ~10k points a millimetre or
two apart, so a radius search at 1.5 cm finds ~100 neighbours per point —
a million pairs. Hashing points into cells of ``eps / 2`` and linking occupied
cells whose centres are at most ``eps`` apart (the 32 neighbours within two
cells) gives the same clusters to within a cell: points closer than about
``eps`` join, gaps wider than about ``eps + cell·√3`` (≈ 2.8 cm at the
default) always separate. Cells are few (hundreds), so linking them and
finding connected components (min-label hooking with pointer jumping) costs
well under a millisecond.

Why numpy only: scipy would do the components, but it is not a dependency of
fetchd (only of the simulator's extras), and the daemon's planner must run on
the robot's minimal install.

Which cluster is the object: the detector's box centre looks at the object,
so the clusters whose points come nearest the box centre's ray (within
``eps`` of the nearest) are candidates, and of those the one with most points
inside the detection box wins — a neighbour in the margin loses to the object
that fills the box. An object stands on the support: a cluster whose lowest
point hangs more than ``FLOATING`` above it (the robot's own stowed arm across
the bottom of the view, close to the camera and so rich in points) is a
candidate only when no cluster standing on the support is — a banana seen past
the arm was otherwise measured as the gripper's 1.6 cm profile.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .cloud import BoxCloud
from .plane import Plane

#: cell offsets within two cells (centre distance ≤ 2 cells = eps), one of each ± pair
_OFFSETS = np.array([o for o in itertools.product(range(-2, 3), repeat=3)
                     if 0 < o[0] ** 2 + o[1] ** 2 + o[2] ** 2 <= 4 and o > (0, 0, 0)], dtype=np.int64)


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected components of ``n`` nodes with edges (a[i], b[i]): each node's smallest member."""
    label = np.arange(n)
    while True:
        la, lb = label[a], label[b]
        if np.array_equal(la, lb):
            return label
        np.minimum.at(label, np.maximum(la, lb), np.minimum(la, lb))   # hook the larger root
        while True:                                                    # jump to the roots
            nxt = label[label]
            if np.array_equal(nxt, label):
                break
            label = nxt


def euclidean_clusters(points, eps: float = 0.015, min_points: int = 30) -> np.ndarray:
    """Cluster labels (N,) of points (N×3): 0 for the largest cluster, 1 the next, …; −1 for
    clusters with fewer than ``min_points`` points."""
    pts = np.asarray(points, dtype=np.float64)
    n = pts.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    cell = eps / 2.0
    ijk = np.floor(pts / cell).astype(np.int64)
    ijk -= ijk.min(axis=0) - 2                        # ≥ 2: offsets never wrap
    dims = ijk.max(axis=0) + 3
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    cells, inverse = np.unique(key, return_inverse=True)
    steps = (_OFFSETS[:, 0] * dims[1] + _OFFSETS[:, 1]) * dims[2] + _OFFSETS[:, 2]
    probe = cells[:, None] + steps[None, :]           # cells × offsets
    pos = np.searchsorted(cells, probe).clip(max=cells.size - 1)
    hit = cells[pos] == probe
    src = np.broadcast_to(np.arange(cells.size)[:, None], probe.shape)[hit]
    comp = _components(cells.size, src, pos[hit])[inverse]
    roots, per_point, sizes = np.unique(comp, return_inverse=True, return_counts=True)
    order = np.argsort(-sizes, kind="stable")         # largest first
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    labels = rank[per_point]
    labels[sizes[per_point] < min_points] = -1
    return labels


#: a cluster whose lowest point is more than this (m) above the support does not stand on it
FLOATING = 0.05


def pick_cluster(points, labels, ray_origin, ray_direction, in_box, eps: float = 0.015,
                 heights=None) -> int:
    """The object's label (see the module docstring), or −1 when there is no cluster.

    ``heights`` (N, optional) are the points' heights above the support; with
    them, clusters standing on it are preferred to floating ones.
    """
    pts = np.asarray(points, dtype=np.float64)
    keep = labels >= 0
    if not keep.any():
        return -1
    rel = pts[keep] - np.asarray(ray_origin, dtype=np.float64)
    dirn = np.asarray(ray_direction, dtype=np.float64)
    along = rel @ dirn
    dist = np.linalg.norm(rel - along[:, None] * dirn, axis=1)
    lab = labels[keep]
    k = int(lab.max()) + 1
    if heights is not None:
        lowest = np.full(k, np.inf)
        np.minimum.at(lowest, lab, np.asarray(heights, dtype=np.float64)[keep])
        standing = lowest <= FLOATING
        if standing.any():
            dist = np.where(standing[lab], dist, np.inf)
    nearest = np.full(k, np.inf)
    np.minimum.at(nearest, lab, dist)
    inside = np.bincount(lab, weights=np.asarray(in_box)[keep].astype(np.float64), minlength=k)
    candidates = np.flatnonzero(nearest <= nearest.min() + eps)
    # most points in the box; ties go to the larger cluster (the smaller label)
    return int(candidates[np.argmax(inside[candidates])])


@dataclass(frozen=True)
class Segmentation:
    """The object's points and its neighbours' (everything else standing on the support)."""

    object_points: np.ndarray      # K×3
    neighbour_points: np.ndarray   # L×3: above the support, not the object
    clusters: int                  # clusters found (not counting noise)
    object_up: np.ndarray | None = None   # K: the object points' surface-normal cosine with vertical
    object_behind: np.ndarray | None = None   # K: True where an occluder borders the point in the image

    @property
    def empty(self) -> bool:
        return self.object_points.shape[0] == 0


def segment_object(cloud: BoxCloud, plane: Plane, *, threshold: float = 0.01, eps: float = 0.015,
                   min_points: int = 30) -> Segmentation:
    """Drop the plane's inliers and everything below it, cluster the rest, pick the object."""
    height = plane.distance(cloud.points)
    above = height > threshold
    pts = cloud.points[above]
    labels = euclidean_clusters(pts, eps, min_points)
    label = pick_cluster(pts, labels, cloud.ray_origin, cloud.ray_direction, cloud.in_box[above], eps,
                         heights=height[above])
    clusters = int(labels.max()) + 1 if labels.size else 0
    if label < 0:
        return Segmentation(np.zeros((0, 3)), pts, clusters)
    mine = labels == label
    up = None if cloud.up is None else cloud.up[above][mine]
    behind = None if cloud.behind is None else cloud.behind[above][mine]
    return Segmentation(pts[mine], pts[~mine], clusters, up, behind)
