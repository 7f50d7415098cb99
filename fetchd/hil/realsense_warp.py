"""Depth registered to colour, warped into the depth sensor's own view, so ``rs.align`` has work to do.

Why: a simulator renders depth from the colour camera's viewpoint, but a
D400's depth comes from its stereo module, 15 mm or so beside the colour
sensor, with its own intrinsics. If the emulator injected the registered
depth as is and declared the sensors coincident, ``rs.align`` in the driver
would be an identity and a misregistration bug in the driver's align path
would pass every test. Warping the depth into the depth sensor's view and
declaring the true extrinsics makes the driver's align undo a real
displacement; a test checks the round trip lands on the source depth.

The warp is a forward splat with a z-buffer: each colour pixel's 3-D point is
moved into the depth frame and projected to the nearest pixel there; where
several land on one pixel the nearest wins, as occlusion does, and the
one-pixel cracks a surface stretched by the new viewpoint leaves are filled
from their neighbours. Pixels the depth sensor sees but the colour camera did
not stay unknown (0 on the wire: no return).
"""

from __future__ import annotations

import numpy as np

from ..drivers.types import Intrinsics


def warp_depth(depth: np.ndarray, src: Intrinsics, dst: Intrinsics, rotation: np.ndarray,
               translation: np.ndarray) -> np.ndarray:
    """``depth`` (metres, NaN unknown, seen with ``src``) as the sensor with ``dst`` sees it.

    ``rotation`` and ``translation`` map points from the destination (depth
    sensor) frame into the source (colour) frame: ``p_src = R p_dst + t``,
    librealsense's depth-to-colour extrinsics.
    """
    if depth.shape != (src.height, src.width):
        raise ValueError(f"depth must be {src.height}x{src.width} for the source intrinsics, "
                         f"got {depth.shape}")
    rot = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
    t = np.asarray(translation, dtype=np.float64).reshape(3)
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0))
    z = depth[v, u].astype(np.float64)
    # R^T (p - t) written out per component: a BLAS call on an n x 3 array is slower than this
    px = (u - src.cx) * (z / src.fx) - t[0]
    py = (v - src.cy) * (z / src.fy) - t[1]
    pz = z - t[2]
    if np.array_equal(rot, np.eye(3)):               # parallel sensors, as a D400's are
        xd, yd, zd = px, py, pz
    else:
        xd = rot[0, 0] * px + rot[1, 0] * py + rot[2, 0] * pz
        yd = rot[0, 1] * px + rot[1, 1] * py + rot[2, 1] * pz
        zd = rot[0, 2] * px + rot[1, 2] * py + rot[2, 2] * pz
    front = zd > 1e-6
    xd, yd, zd = xd[front], yd[front], zd[front]
    ud = dst.fx * xd / zd + dst.cx
    vd = dst.fy * yd / zd + dst.cy
    ui, vi = np.rint(ud).astype(np.int64), np.rint(vd).astype(np.int64)
    inside = (ui >= 0) & (ui < dst.width) & (vi >= 0) & (vi < dst.height)
    flat, zs = vi[inside] * dst.width + ui[inside], zd[inside]
    out = np.full(dst.height * dst.width, np.inf)
    np.minimum.at(out, flat, zs)                      # the z-buffer: nearest wins
    out = np.where(np.isinf(out), np.nan, out).astype(np.float32).reshape(dst.height, dst.width)
    _fill_cracks(out)
    return out


def _fill_cracks(img: np.ndarray) -> None:
    """Fill one-pixel holes between two known pixels (a row or a column) with the farther one.

    A surface the new viewpoint stretches lands on every other pixel here and
    there; the farther neighbour is what a hole at an occlusion edge shows.
    """
    for axis in (1, 0):
        hole = np.isnan(img)
        a = np.roll(img, 1, axis=axis)
        b = np.roll(img, -1, axis=axis)
        fill = hole & np.isfinite(a) & np.isfinite(b)
        edge = [slice(None)] * 2
        edge[axis] = [0, -1]
        fill[tuple(edge)] = False                     # np.roll wraps around: not a neighbour
        img[fill] = np.maximum(a, b)[fill]


def to_z16(depth: np.ndarray, units: float) -> np.ndarray:
    """Metres (NaN unknown) to the wire's uint16 counts of ``units`` metres (0: no return)."""
    counts = np.where(np.isfinite(depth), np.rint(depth / units), 0.0)
    return np.clip(counts, 0, 65535).astype(np.uint16)
