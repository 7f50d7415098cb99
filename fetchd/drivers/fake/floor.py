"""Analytic images of a flat, checkered floor: the fake camera's only scene.

Depth is exact (ray-plane intersection per pixel) so that tests of
back-projection, registration and mapping can compare against geometry rather
than against another implementation. Depth is the optical-axis distance (z in
the optical frame), as RGB-D cameras report it; it is NaN above the horizon and
beyond the sensor's range. Colour is a deterministic checkerboard darkening
with distance, registered pixel for pixel to the depth.
"""

from __future__ import annotations

import math

import numpy as np

from ..types import Intrinsics

#: optical frame (x right, y down, z forward) axes expressed in the base frame (x fwd, y left, z up)
_OPTICAL_TO_BASE_LEVEL = np.array([[0.0, 0.0, 1.0],
                                   [-1.0, 0.0, 0.0],
                                   [0.0, -1.0, 0.0]])

MAX_RANGE_M = 10.0
TILE_M = 0.25
_LIGHT = np.array([205.0, 190.0, 160.0])
_DARK = np.array([95.0, 80.0, 65.0])
_WALL = np.array([150.0, 165.0, 185.0])


def camera_pose(height_m: float, tilt_deg: float) -> np.ndarray:
    """4x4 optical-frame -> base-frame transform of a camera above the base origin.

    ``tilt_deg`` pitches the optical axis about the base y axis; negative looks down.
    """
    a = -math.radians(tilt_deg)  # rotation about +y that lowers the forward axis for tilt < 0
    ry = np.array([[math.cos(a), 0.0, math.sin(a)],
                   [0.0, 1.0, 0.0],
                   [-math.sin(a), 0.0, math.cos(a)]])
    pose = np.eye(4)
    pose[:3, :3] = ry @ _OPTICAL_TO_BASE_LEVEL
    pose[:3, 3] = (0.0, 0.0, height_m)
    return pose


def render_floor(intr: Intrinsics, pose: np.ndarray,
                 max_range: float = MAX_RANGE_M) -> tuple[np.ndarray, np.ndarray]:
    """(depth H×W float32 metres, colour H×W×3 uint8) of the floor plane z = 0."""
    u, v = np.meshgrid(np.arange(intr.width, dtype=np.float64),
                       np.arange(intr.height, dtype=np.float64))
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)
    dirs = rays @ pose[:3, :3].T          # base-frame direction per pixel, optical z = 1
    origin = pose[:3, 3]
    dz = dirs[..., 2]
    floor = dz < -1e-12                    # rays that descend meet the floor
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(floor, -origin[2] / dz, np.nan)   # = optical z-depth since ray z = 1
    depth = np.where(floor & (s <= max_range), s, np.nan).astype(np.float32)

    x = origin[0] + s * dirs[..., 0]
    y = origin[1] + s * dirs[..., 1]
    with np.errstate(invalid="ignore"):
        parity = (np.floor(x / TILE_M) + np.floor(y / TILE_M)) % 2 == 0
        dist = np.sqrt(x * x + y * y)
    shade = np.clip(1.0 - 0.05 * np.nan_to_num(dist, nan=0.0), 0.35, 1.0)[..., None]
    color = np.where(parity[..., None], _LIGHT, _DARK) * shade
    wall = _WALL * (0.8 + 0.2 * (v / max(intr.height - 1, 1)))[..., None]
    color = np.where(floor[..., None], color, wall)
    return depth, np.clip(np.rint(color), 0, 255).astype(np.uint8)
