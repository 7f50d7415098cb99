"""Camera geometry: back-projection, rigid transforms, depth-to-colour registration.

Three things the original robot got wrong live here, each as a small pure
function that tests can check to the millimetre:

* **Depth of a detection** (:func:`box_depth`): one pixel at a box's centre is
  often background (a mug's handle, the gap between banana and bowl) or a
  flying pixel at an edge. The estimate uses the box's *core* (its central
  part, where the object is), splits the valid depths there into clusters at
  depth gaps, keeps the nearest cluster that holds a fair share of the pixels
  (objects stand in front of their background) and takes the median of the
  central 50 % of that cluster.
* **Frames** (:func:`pose2d_matrix`, :func:`camera_to_world`): ``RGBDFrame``
  carries the camera optical → base transform *at capture*; the base → world
  transform is the robot's planar pose at the same stamp (see
  :mod:`.pose_buffer`). Keeping the two apart is what lets a lagging camera be
  paired with the right pose.
* **Registration** (:func:`register_depth`): a depth camera looks from a
  slightly different place, with different intrinsics, than the colour camera.
  Each depth pixel is back-projected with the depth intrinsics, moved by the
  depth → colour extrinsic and projected into the colour image, keeping the
  nearest surface where several land on one pixel (a z-buffer). The sim's
  ``misregistration_px`` knob is the special case of a depth principal point
  shifted by that many pixels (:func:`shifted_depth_intrinsics`).

Conventions: pixel ``(u, v)`` is column ``u``, row ``v``, with pixel centres at
integer coordinates (as :class:`~fetchd.drivers.types.Intrinsics` places the
principal point at ``(w − 1)/2``); the optical frame is x right, y down, z
forward; transforms are 4×4 homogeneous matrices ``T_a_from_b`` mapping points
in frame b to frame a. Depth is z along the optical axis, not range.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..drivers.types import Intrinsics, Pose2D

__all__ = ["DepthEstimate", "backproject", "project", "box_depth", "box_point",
           "pose2d_matrix", "matrix_pose2d", "invert_transform", "transform_points",
           "camera_to_world", "register_depth", "shifted_depth_intrinsics", "DepthRegistration"]


# ---------------------------------------------------------------- pinhole

def backproject(u, v, z, intr: Intrinsics) -> np.ndarray:
    """Pixels ``(u, v)`` at depth ``z`` → points (…×3) in the optical frame."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    x = (u - intr.cx) / intr.fx * z
    y = (v - intr.cy) / intr.fy * z
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def project(points, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (…×3, optical frame) → ``(u, v, z)``; points with z ≤ 0 give NaN pixels."""
    pts = np.asarray(points, dtype=np.float64)
    z = pts[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(z > 0, 1.0 / z, np.nan)
    return pts[..., 0] * inv * intr.fx + intr.cx, pts[..., 1] * inv * intr.fy + intr.cy, z


# ---------------------------------------------------------------- robust depth of a box

@dataclass(frozen=True)
class DepthEstimate:
    """The depth of a box's object and the evidence for it.

    ``z`` is metres along the optical axis; ``u``, ``v`` the median pixel of the
    pixels that support it (the object's visible centre, which need not be the
    box centre when background was cut away); ``n_valid`` counts the core
    pixels with any depth, ``n_inliers`` those in the chosen cluster, and
    ``n_core`` all core pixels, so ``support = n_inliers / n_core`` says how
    much of the core the estimate rests on. ``spread`` is the inter-quartile
    range of the cluster (m): large means a slanted or noisy surface.
    """

    z: float
    u: float
    v: float
    n_valid: int
    n_inliers: int
    n_core: int
    spread: float

    @property
    def support(self) -> float:
        return self.n_inliers / self.n_core if self.n_core else 0.0


def _core_slice(box, shape: tuple[int, int], core: float) -> tuple[slice, slice]:
    """Rows and columns of the central ``core`` fraction (per side) of a box, clipped to the image."""
    h, w = shape
    x1, y1, x2, y2 = (float(b) for b in box)
    if not all(math.isfinite(b) for b in (x1, y1, x2, y2)) or x2 <= x1 or y2 <= y1:
        raise ValueError(f"box must be finite x1 < x2, y1 < y2, got {box!r}")
    cx, cy = (x1 + x2) / 2.0, (y1 + y2) / 2.0
    hw, hh = (x2 - x1) * core / 2.0, (y2 - y1) * core / 2.0
    # at least one pixel: the one nearest the centre
    c0 = max(0, min(w - 1, int(math.floor(cx - hw + 0.5))))
    c1 = max(c0 + 1, min(w, int(math.ceil(cx + hw - 0.5)) + 1))
    r0 = max(0, min(h - 1, int(math.floor(cy - hh + 0.5))))
    r1 = max(r0 + 1, min(h, int(math.ceil(cy + hh - 0.5)) + 1))
    return slice(r0, r1), slice(c0, c1)


def _near_cluster(z_sorted: np.ndarray, gap_abs: float, gap_rel: float,
                  min_fraction: float) -> tuple[int, int]:
    """Index range [a, b) of the nearest cluster holding ≥ ``min_fraction`` of the depths.

    Clusters are split where consecutive sorted depths differ by more than
    ``max(gap_abs, gap_rel · z)``: a histogram with bins that adapt to the
    data, so an object 10 cm in front of a wall separates at 1 m and at 4 m
    alike. If no cluster is large enough, the largest one wins.
    """
    n = z_sorted.size
    gaps = np.diff(z_sorted)
    limit = np.maximum(gap_abs, gap_rel * z_sorted[:-1])
    cuts = np.flatnonzero(gaps > limit) + 1
    bounds = np.concatenate(([0], cuts, [n]))
    sizes = np.diff(bounds)
    big = np.flatnonzero(sizes >= min_fraction * n)
    k = int(big[0]) if big.size else int(np.argmax(sizes))
    return int(bounds[k]), int(bounds[k + 1])


def box_depth(depth: np.ndarray, box, *, core: float = 0.5, min_valid: int = 5,
              gap_abs: float = 0.05, gap_rel: float = 0.03,
              min_fraction: float = 0.2) -> DepthEstimate | None:
    """Robust depth of the object in ``box`` (x1, y1, x2, y2 in pixels) of a registered depth image.

    Returns None when fewer than ``min_valid`` core pixels have depth (the
    caller reports "no depth" rather than inventing a position). See the module
    docstring for the method; ``core`` is the fraction of the box's width and
    height kept around its centre.
    """
    if not 0.0 < core <= 1.0:
        raise ValueError(f"core must be in (0, 1], got {core!r}")
    if depth.ndim != 2:
        raise ValueError(f"depth must be H×W, got shape {depth.shape}")
    rows, cols = _core_slice(box, depth.shape, core)
    patch = depth[rows, cols]
    n_core = patch.size
    valid = np.isfinite(patch) & (patch > 0)
    n_valid = int(valid.sum())
    if n_valid < min_valid:
        return None
    vv, uu = np.nonzero(valid)
    zz = patch[valid].astype(np.float64)
    order = np.argsort(zz, kind="stable")
    zs = zz[order]
    a, b = _near_cluster(zs, gap_abs, gap_rel, min_fraction)
    cluster = zs[a:b]
    q1, q3 = np.percentile(cluster, (25.0, 75.0))
    mid = cluster[(cluster >= q1) & (cluster <= q3)]
    z = float(np.median(mid))
    idx = order[a:b]
    u = float(np.median(uu[idx])) + cols.start
    v = float(np.median(vv[idx])) + rows.start
    return DepthEstimate(z=z, u=u, v=v, n_valid=n_valid, n_inliers=int(b - a), n_core=int(n_core),
                         spread=float(q3 - q1))


def box_point(depth: np.ndarray, box, intr: Intrinsics, **kw) -> tuple[np.ndarray, DepthEstimate] | None:
    """The object's point in the optical frame (3,) and its :class:`DepthEstimate`, or None."""
    est = box_depth(depth, box, **kw)
    if est is None:
        return None
    return backproject(est.u, est.v, est.z, intr), est


# ---------------------------------------------------------------- rigid transforms

def pose2d_matrix(pose: Pose2D) -> np.ndarray:
    """4×4 base → world transform of a planar pose (the base frame lies on the floor)."""
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    return np.array([[c, -s, 0.0, pose.x], [s, c, 0.0, pose.y],
                     [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def matrix_pose2d(t: np.ndarray) -> Pose2D:
    """The planar part of a 4×4 transform (heading from its rotated x axis)."""
    t = np.asarray(t, dtype=np.float64)
    return Pose2D(float(t[0, 3]), float(t[1, 3]), math.atan2(t[1, 0], t[0, 0]))


def invert_transform(t: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4×4 transform (transpose the rotation; no general inverse needed)."""
    t = np.asarray(t, dtype=np.float64)
    r, p = t[:3, :3], t[:3, 3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ p
    return out


def transform_points(t: np.ndarray, points) -> np.ndarray:
    """Apply a 4×4 transform to points (…×3)."""
    pts = np.asarray(points, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    return pts @ t[:3, :3].T + t[:3, 3]


def camera_to_world(camera_pose: np.ndarray, base_pose: Pose2D) -> np.ndarray:
    """4×4 optical → world transform: the base's world pose composed with the optical → base pose."""
    return pose2d_matrix(base_pose) @ np.asarray(camera_pose, dtype=np.float64)


# ---------------------------------------------------------------- registration

def shifted_depth_intrinsics(color: Intrinsics, shift_px: float) -> Intrinsics:
    """Depth intrinsics of a depth image shifted ``shift_px`` right of the colour image.

    The simulator's ``misregistration_px = N`` moves depth pixel ``u`` to
    ``u + N``: the depth camera then behaves as one with the colour camera's
    intrinsics but its principal point N pixels to the right and no
    extrinsic offset. Registering with these intrinsics and the identity
    extrinsic undoes the fault.
    """
    return Intrinsics(color.width, color.height, color.fx, color.fy, color.cx + shift_px, color.cy)


@functools.lru_cache(maxsize=8)
def _rays(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel (u − cx)/fx and (v − cy)/fy of an image (x, y of the ray at z = 1), read-only."""
    u = ((np.arange(intr.width, dtype=np.float64) - intr.cx) / intr.fx).astype(np.float32)
    v = ((np.arange(intr.height, dtype=np.float64) - intr.cy) / intr.fy).astype(np.float32)
    rx, ry = np.broadcast_to(u, (intr.height, intr.width)), np.broadcast_to(v[:, None], (intr.height, intr.width))
    return rx, ry


def register_depth(depth: np.ndarray, depth_intr: Intrinsics, color_intr: Intrinsics,
                   color_from_depth: np.ndarray | None = None) -> np.ndarray:
    """Reproject a depth image into the colour camera's pixel grid (H×W float32, NaN = unknown).

    ``color_from_depth`` is the 4×4 transform from the depth camera's optical
    frame to the colour camera's (identity when omitted). Every valid depth
    pixel is back-projected, transformed and rounded to the nearest colour
    pixel; where several land on one pixel the nearest surface wins, as it
    would occlude the others. The output depth is z in the colour frame.
    Colour pixels no depth pixel lands on stay NaN — at equal resolutions
    these are the occlusion shadows; a colour image much finer than the depth
    image also gets pinholes, which :func:`box_depth` tolerates as missing
    depth rather than guessing.
    """
    depth = np.asarray(depth)
    if depth.shape != (depth_intr.height, depth_intr.width):
        raise ValueError(f"depth is {depth.shape}, depth intrinsics say "
                         f"{depth_intr.height}x{depth_intr.width}")
    # whole-image float32 arithmetic on cached per-pixel rays: no gathers, no (N×3) matmuls;
    # float32 keeps pixel positions to ~1e-4 px, far inside the rounding to a pixel
    rx, ry = _rays(depth_intr)
    with np.errstate(invalid="ignore"):
        z = np.where(depth > 0, depth, np.nan).astype(np.float32, copy=False)
    x = rx * z
    y = ry * z
    if color_from_depth is not None:
        t = np.asarray(color_from_depth, dtype=np.float32)
        x, y, z = (t[0, 0] * x + t[0, 1] * y + t[0, 2] * z + t[0, 3],
                   t[1, 0] * x + t[1, 1] * y + t[1, 2] * z + t[1, 3],
                   t[2, 0] * x + t[2, 1] * y + t[2, 2] * z + t[2, 3])
    w, h = color_intr.width, color_intr.height
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / z
        ui = np.rint(x * inv * np.float32(color_intr.fx) + np.float32(color_intr.cx))
        vi = np.rint(y * inv * np.float32(color_intr.fy) + np.float32(color_intr.cy))
        keep = (z > 0) & (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)   # False for NaN
    flat = vi[keep].astype(np.int64) * w + ui[keep].astype(np.int64)
    zbuf = np.full(h * w, np.inf, dtype=np.float32)   # same dtype as z: ufunc.at's fast path
    np.minimum.at(zbuf, flat, z[keep])
    zbuf[np.isinf(zbuf)] = np.nan
    return zbuf.reshape(h, w)


@dataclass(frozen=True)
class DepthRegistration:
    """How a driver's depth image relates to its colour image: the depth camera's
    intrinsics and the depth → colour extrinsic (identity when None).

    Held by whoever knows the camera (a RealSense driver reads both from the
    device; a test of the sim's misregistration knob uses
    :func:`shifted_depth_intrinsics`) and applied once per frame, before any
    box is localised in it.
    """

    depth_intrinsics: Intrinsics
    color_from_depth: np.ndarray | None = None

    def apply(self, depth: np.ndarray, color_intr: Intrinsics) -> np.ndarray:
        return register_depth(depth, self.depth_intrinsics, color_intr, self.color_from_depth)
