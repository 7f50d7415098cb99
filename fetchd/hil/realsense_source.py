"""What feeds the RealSense emulator: a frame source, and a synthetic one (a floor and a box).

Why a protocol: the emulator only turns registered colour + depth into what a
D400 puts on the wire; where the pictures come from is someone else's
business. The HIL provider implements :class:`FrameSource` on the
simulator's camera; the tests use :class:`SyntheticSource`, a deterministic
scene rendered analytically (no pybullet), paced on an injected clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..clock import Clock
from ..description.kinematics import OPTICAL_IN_LINK, axis_rotation
from ..drivers.types import Intrinsics

#: valid depth range of a D435, metres: nearer or farther is no return
DEPTH_MIN, DEPTH_MAX = 0.2, 10.0


@dataclass(frozen=True)
class SourceFrame:
    """One capture: ``rgb`` H×W×3 uint8, ``depth`` H×W float32 metres registered to ``rgb``
    (NaN where unknown), ``stamp`` the capture time in seconds on the source's clock."""

    rgb: np.ndarray
    depth: np.ndarray
    stamp: float
    intrinsics: Intrinsics


@runtime_checkable
class FrameSource(Protocol):
    """Registered colour + depth at a fixed rate with fixed colour intrinsics.

    A source that holds its clock for the frames it hands out may also offer
    ``idle()``: the emulator calls it whenever it stops reading (paused,
    unplugged), so the source lets go of what it holds.
    """

    @property
    def intrinsics(self) -> Intrinsics:
        """Intrinsics of every frame's colour image (the emulator's colour stream profile)."""

    @property
    def fps(self) -> int:
        """Frames per second (the emulator's stream profiles and ``actual_fps`` metadata)."""

    def next_frame(self, timeout: float) -> SourceFrame | None:
        """Block until the next frame is due and return it; None if none is due within ``timeout`` s."""


def look_down_pose(height: float, tilt_deg: float) -> np.ndarray:
    """Base ← optical frame of a camera ``height`` m above the floor, pitched ``tilt_deg`` (negative: down)."""
    pose = np.eye(4)
    pose[:3, :3] = axis_rotation((0.0, 1.0, 0.0), -math.radians(tilt_deg)) @ OPTICAL_IN_LINK
    pose[2, 3] = height
    return pose


@dataclass(frozen=True)
class Box:
    """An axis-aligned box standing on the floor, in the base frame (metres)."""

    x0: float = 0.80
    x1: float = 1.10
    y0: float = -0.15
    y1: float = 0.15
    height: float = 0.20


def render_scene(intr: Intrinsics, pose: np.ndarray, box: Box) -> tuple[np.ndarray, np.ndarray]:
    """(rgb, depth) of a checkered floor (0.25 m squares) with ``box`` on it, ray-cast per pixel."""
    u, v = np.meshgrid(np.arange(intr.width, dtype=np.float64), np.arange(intr.height, dtype=np.float64))
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)
    d = rays @ pose[:3, :3].T                       # per-pixel direction in the base frame, z_opt = 1
    o = pose[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(d[..., 2] < 0, -o[2] / d[..., 2], np.inf)
        lo = np.array([box.x0, box.y0, 0.0])
        hi = np.array([box.x1, box.y1, box.height])
        t1, t2 = (lo - o) / d, (hi - o) / d
    t_near = np.nanmax(np.minimum(t1, t2), axis=-1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit_box = (t_near <= t_far) & (t_far > 0) & (t_near < t_floor)
    t = np.where(hit_box, t_near, t_floor)         # along a ray with z_opt = 1, t is the depth
    depth = np.where((t >= DEPTH_MIN) & (t <= DEPTH_MAX), t, np.nan).astype(np.float32)
    p = o + d * np.where(np.isfinite(t), t, 0.0)[..., None]
    checker = (np.floor(p[..., 0] / 0.25) + np.floor(p[..., 1] / 0.25)) % 2
    rgb = np.where(checker[..., None] > 0, np.array([200, 190, 170]), np.array([90, 80, 70]))
    # the box: red, each face its own shade (which slab the ray entered through)
    entry_axis = np.argmax(np.minimum(t1, t2), axis=-1)
    shade = np.array([1.0, 0.75, 0.55])[entry_axis]
    box_rgb = (np.array([210.0, 40.0, 30.0]) * shade[..., None])
    rgb = np.where(hit_box[..., None], box_rgb, rgb)
    rgb = np.where(np.isfinite(depth)[..., None], rgb, np.array([120, 150, 200]))  # sky: no return
    return rgb.astype(np.uint8), depth


class SyntheticSource:
    """A still scene -- floor and a box -- delivered at ``fps`` on ``clock``, bit-identical every run.

    Frame ``k`` is due at the first call's time plus ``k / fps``; ``next_frame``
    waits for it with ``clock.sleep_until`` (a real wait on a monotonic clock,
    a jump on a manual one). A caller that stopped asking (the emulator
    paused) resumes at the frame due now, not with a backlog. On a manual clock
    nothing paces it: an emulator pumping it runs as fast as the CPU allows.
    """

    def __init__(self, clock: Clock, width: int = 640, height: int = 480, fps: int = 15,
                 hfov_deg: float = 55.0, camera_height: float = 0.55, tilt_deg: float = -30.0,
                 box: Box = Box()) -> None:
        if not (isinstance(fps, int) and 1 <= fps <= 90):
            raise ValueError(f"fps must be an integer in [1, 90], got {fps!r}")
        self.clock = clock
        self._fps = fps
        self._intr = Intrinsics.from_fov(width, height, hfov_deg)
        self.pose = look_down_pose(camera_height, tilt_deg)
        rgb, depth = render_scene(self._intr, self.pose, box)
        rgb.setflags(write=False)
        depth.setflags(write=False)
        self._rgb, self._depth = rgb, depth
        self._t0: float | None = None
        self._k = 0

    @property
    def intrinsics(self) -> Intrinsics:
        return self._intr

    @property
    def fps(self) -> int:
        return self._fps

    @property
    def images(self) -> tuple[np.ndarray, np.ndarray]:
        """The (rgb, depth) every frame carries."""
        return self._rgb, self._depth

    def next_frame(self, timeout: float) -> SourceFrame | None:
        now = self.clock.now()
        if self._t0 is None:
            self._t0 = now
        self._k = max(self._k, math.ceil((now - self._t0) * self._fps - 1e-9))
        due = self._t0 + self._k / self._fps
        if due > now + timeout:
            self.clock.sleep_until(now + timeout)
            return None
        self.clock.sleep_until(due)
        self._k += 1
        return SourceFrame(self._rgb, self._depth, due, self._intr)
