"""A detection box and its RGB-D frame → the point cloud to plan a grasp on, in ``base_link``.

Why a margin: a detector's box hugs the object, but the planner also needs
the surface the object stands on (to fit and remove it, and to keep the
fingers above it) and the things beside it (to keep the fingers clear), so
the box grows by ``margin`` of its width and height on each side, clipped to
the image.

Why ``base_link`` and the pose at capture: grasp heights, the support plane's
tilt and the arm's reach are all judged in the robot's frame; the frame's
``camera_pose`` is the optical → base transform when the frame was taken, so a
head that moved since does not shift the cloud.

The cloud keeps, per point, whether its pixel lies inside the detection box
itself and inside the box's core (its central half): the plane fit uses the
core to refuse a "support" that cuts through the object, and the cluster
choice prefers the cluster that fills the box. It also keeps how level each
point's surface is (:func:`surface_up`, from the organised image grid, no
neighbour search): the support is fitted on level points only, and the sweep
asks whether the far side of an object was seen. And it keeps which points
lie just behind an occluder (:func:`behind_occluder`: a pixel next to them
holds something much nearer the camera — the robot's own arm across the bottom
of the view, a neighbour in front): the object may go on behind it unseen, so
the sweep does not trust an extent that ends there. Pixel centres are at
integer coordinates, as in :mod:`fetchd.perception.geometry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..drivers.types import RGBDFrame
from ..perception.geometry import backproject, transform_points

#: the fraction of the box (per side) that counts as its core
CORE = 0.5
#: surface normals span this many pixels each way (at stride 1)
NORMAL_BASELINE_PX = 8
#: a pixel whose neighbour (up to this many pixels away, at stride 1) is nearer the camera ...
OCCLUSION_PX = 2
#: ... by more than this (m of depth) lies behind an occluder: more than a graspable object's
#: own limb changes depth over a pixel or two (a 7 cm cylinder's, ~1.5 cm at 0.6 m), far less
#: than the gap to a separate surface in front
OCCLUSION_GAP = 0.03


@dataclass(frozen=True)
class BoxCloud:
    """The valid-depth points of an expanded box, in ``base_link``.

    ``points`` is N×3; ``pixels`` N×2 (column u, row v); ``in_box`` and
    ``in_core`` are N bool masks (inside the detection box / its central
    half); ``crop`` the pixel rectangle read, ``(c0, r0, c1, r1)`` end-exclusive;
    ``stride`` the pixel step used (1 unless the crop held more than
    ``max_points`` pixels); ``ray_origin`` the camera centre and ``ray_direction``
    the unit ray through the box centre, both in ``base_link``; ``up`` (N,) the
    cosine between each point's local surface normal and vertical (NaN where
    its neighbours lack depth), see :func:`surface_up`; ``behind`` (N,) True
    where a pixel beside the point holds a surface much nearer the camera, see
    :func:`behind_occluder`.
    """

    points: np.ndarray
    pixels: np.ndarray
    in_box: np.ndarray
    in_core: np.ndarray
    crop: tuple[int, int, int, int]
    stride: int
    ray_origin: np.ndarray
    ray_direction: np.ndarray
    up: np.ndarray | None = None
    behind: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.points.shape[0])


def _check_box(box) -> tuple[float, float, float, float]:
    x1, y1, x2, y2 = (float(b) for b in box)
    if not all(math.isfinite(b) for b in (x1, y1, x2, y2)) or x2 <= x1 or y2 <= y1:
        raise ValueError(f"box must be finite x1 < x2, y1 < y2 (pixels), got {tuple(box)!r}")
    return x1, y1, x2, y2


def _pixel_range(lo: float, hi: float, size: int) -> tuple[int, int]:
    """Indices [a, b) of the pixels whose centres lie in [lo, hi], clipped to [0, size)."""
    a = max(0, int(math.ceil(lo)))
    b = min(size, int(math.floor(hi)) + 1)
    return a, max(a, b)


def expand_box(box, width: int, height: int, margin: float = 0.10) -> tuple[int, int, int, int]:
    """The pixel rectangle ``(c0, r0, c1, r1)`` (end-exclusive) of ``box`` grown by ``margin``.

    ``margin`` is the fraction of the box's width (height) added on the left
    and on the right (top and bottom); the result is clipped to the image and
    may be empty (c0 == c1) for a box wholly outside it.
    """
    if not (math.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a finite fraction >= 0, got {margin!r}")
    x1, y1, x2, y2 = _check_box(box)
    mx, my = (x2 - x1) * margin, (y2 - y1) * margin
    c0, c1 = _pixel_range(x1 - mx, x2 + mx, width)
    r0, r1 = _pixel_range(y1 - my, y2 + my, height)
    return c0, r0, c1, r1


def box_cloud(frame: RGBDFrame, box, *, margin: float = 0.10, max_points: int = 20000) -> BoxCloud:
    """Crop ``frame``'s depth to ``box`` (x1, y1, x2, y2 px) grown by ``margin`` → a :class:`BoxCloud`.

    Pixels with unknown depth (NaN, zero, negative) are dropped. When the crop
    has more than ``max_points`` pixels it is read with a stride ``s`` (every
    s-th row and column), which keeps planning time bounded for an object
    seen from very close.
    """
    intr = frame.intrinsics
    x1, y1, x2, y2 = _check_box(box)
    c0, r0, c1, r1 = expand_box(box, intr.width, intr.height, margin)
    area = (c1 - c0) * (r1 - r0)
    stride = max(1, int(math.ceil(math.sqrt(area / max_points)))) if area > max_points > 0 else 1
    cols = np.arange(c0, c1, stride)
    rows = np.arange(r0, r1, stride)
    pose = np.asarray(frame.camera_pose, dtype=np.float64)
    bx, by = (x1 + x2) / 2.0, (y1 + y2) / 2.0
    ray = pose[:3, :3] @ backproject(bx, by, 1.0, intr)
    origin, direction = pose[:3, 3].copy(), ray / np.linalg.norm(ray)
    if cols.size == 0 or rows.size == 0:
        empty = np.zeros((0, 3))
        return BoxCloud(empty, np.zeros((0, 2), dtype=np.int64), np.zeros(0, bool), np.zeros(0, bool),
                        (c0, r0, c1, r1), stride, origin, direction)
    # normals need neighbours k strided pixels away: read a border of k round the crop too,
    # or pixels at the crop's edge would see one side only (a face below a table's edge, level)
    k = max(1, int(round(NORMAL_BASELINE_PX / stride)))
    rows_p = r0 + stride * np.arange(-k, rows.size + k)
    cols_p = c0 + stride * np.arange(-k, cols.size + k)
    rows_p, cols_p = rows_p[(rows_p >= 0) & (rows_p < intr.height)], cols_p[(cols_p >= 0) & (cols_p < intr.width)]
    top, left = int(np.searchsorted(rows_p, r0)), int(np.searchsorted(cols_p, c0))
    patch = frame.depth[rows_p[:, None], cols_p[None, :]].astype(np.float64)
    with np.errstate(invalid="ignore"):
        valid_p = np.isfinite(patch) & (patch > 0)
    grid_p = transform_points(pose, backproject(cols_p[None, :], rows_p[:, None],
                                                np.where(valid_p, patch, np.nan), intr))
    inner = (slice(top, top + rows.size), slice(left, left + cols.size))
    up_grid = surface_up(grid_p, k)[inner]
    behind_grid = behind_occluder(np.where(valid_p, patch, np.nan),
                                  max(1, int(round(OCCLUSION_PX / stride))))[inner]
    grid, valid = grid_p[inner], valid_p[inner]
    vi, ui = np.nonzero(valid)
    u, v = cols[ui], rows[vi]
    points = grid[vi, ui]
    hw, hh = (x2 - x1) * CORE / 2.0, (y2 - y1) * CORE / 2.0
    in_box = (u >= x1) & (u <= x2) & (v >= y1) & (v <= y2)
    in_core = (np.abs(u - bx) <= hw) & (np.abs(v - by) <= hh)
    return BoxCloud(points, np.stack([u, v], axis=1), in_box, in_core, (c0, r0, c1, r1), stride,
                    origin, direction, up_grid[vi, ui], behind_grid[vi, ui])


def behind_occluder(depth: np.ndarray, reach: int, gap: float = OCCLUSION_GAP) -> np.ndarray:
    """H×W bool: pixels with a neighbour up to ``reach`` pixels away along a row or a column whose
    depth is smaller by more than ``gap`` (m).

    Why: a camera sees the near side of an object only where nothing stands
    in front of it. Where the image of a nearer surface (the robot's own
    stowed arm across the bottom of the view, a neighbour in front) borders
    the object's, the object may go on behind it: its extent there is a lower
    bound, like an unseen far side — a banana whose lower half hides behind
    the arm measured 1.9 cm of its 3.8 cm girth. The test is on depth alone
    (no clusters yet), so it costs a few array shifts. Unknown depth is not an
    occluder (a stereo camera's shadow beside every edge would flag them all).
    """
    h, w = depth.shape
    out = np.zeros((h, w), dtype=bool)
    with np.errstate(invalid="ignore"):
        for d in range(1, reach + 1):
            if d < h:
                out[d:] |= depth[:-d] < depth[d:] - gap
                out[:-d] |= depth[d:] < depth[:-d] - gap
            if d < w:
                out[:, d:] |= depth[:, :-d] < depth[:, d:] - gap
                out[:, :-d] |= depth[:, d:] < depth[:, :-d] - gap
    return out


def surface_up(grid: np.ndarray, k: int) -> np.ndarray:
    """|cos| of the angle between each grid point's surface normal and vertical (H×W, NaN unknown).

    The normal is the cross product of the differences to the points ``k``
    pixels away across and down the image (an organised cloud needs no
    neighbour search). Each direction has two one-sided differences; one that
    jumps (``JUMP`` times longer than the other: a depth edge to the background)
    is dropped, and of the local planes the remaining ones span, the least level
    counts — so a pixel on a table's front face just below its edge, whose
    upward neighbour is on the top, does not pass for level. A baseline of
    several pixels (≈1 cm on the object) keeps depth noise from swinging it.

    Why: the planner fits the support only on points whose surface is roughly
    level; a table's front face or an object's side, seen in the margin, can
    otherwise outnumber a grazing table top.
    """
    h, w, _ = grid.shape
    if h <= k or w <= k:
        return np.full((h, w), np.nan)
    fwd_x, back_x = np.full_like(grid, np.nan), np.full_like(grid, np.nan)
    fwd_x[:, :-k] = grid[:, k:] - grid[:, :-k]
    back_x[:, k:] = fwd_x[:, :-k]
    fwd_y, back_y = np.full_like(grid, np.nan), np.full_like(grid, np.nan)
    fwd_y[:-k] = grid[k:] - grid[:-k]
    back_y[k:] = fwd_y[:-k]
    xs, ys = _sides(fwd_x, back_x), _sides(fwd_y, back_y)
    up = np.full((h, w), np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        for dx, okx in xs:
            for dy, oky in ys:
                n = np.cross(dx, dy)
                c = np.abs(n[..., 2]) / np.linalg.norm(n, axis=-1)
                up = np.where(okx & oky & np.isfinite(c), np.minimum(up, c), up)
    return np.where(np.isfinite(up), up, np.nan)


#: a one-sided difference this many times longer than the other side's is a jump (a depth edge)
JUMP = 3.0


def _sides(fwd: np.ndarray, back: np.ndarray):
    """The two one-sided differences with their validity: finite, and not a jump."""
    nf, nb = np.linalg.norm(fwd, axis=-1), np.linalg.norm(back, axis=-1)
    with np.errstate(invalid="ignore"):
        ok_f = np.isfinite(nf) & ~(nf > JUMP * nb)
        ok_b = np.isfinite(nb) & ~(nb > JUMP * nf)
    return ((fwd, ok_f), (back, ok_b))
