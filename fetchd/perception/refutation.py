"""Negative evidence: a confirmed target whose place is in plain view, frame after frame,
with nothing detected there, is not there.

A tracked estimate can be confidently wrong. A small box far away reads the depth of
whatever lies a few pixels beside the object (misregistration), so a banana 5 m off was
placed, eleven times running, 1.5 m nearer on the same bearing (navigation random world
12, realism knobs on); and a drifting pose puts a good placement in the wrong place. The
approach then drives to an empty spot and declares it reached. A person would notice on
the way that the spot is empty. :class:`Refuter` does that: for each confirmed target of
a class the detector looks for, it projects the estimate into each detection frame and,
when the spot lies well inside the image, near enough to be detected and not hidden
behind something nearer (the registered depth at that pixel is not in front of it), asks
whether any detection of the class covers it. ``misses`` such frames running, with no
detection there between them, withdraw the target (the tracker drops the track); one
detection there resets the count.

What it never counts: a spot outside the image or too near its edge, beyond
:data:`MAX_RANGE` (a small far object is missed by real detectors), nearer than
:data:`MIN_RANGE` (below the camera's view), with no depth at it, or behind something nearer — the carried
object, a table edge seen from below, the robot's own arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..drivers.types import Pose2D, RGBDFrame
from .geometry import camera_to_world, invert_transform, project, transform_points

#: frames running in which the spot was in plain view and empty before a target is withdrawn
MISSES = 5
#: the check looks no farther than this (m, along the optical axis): a far object is small,
#: and detectors miss small objects
MAX_RANGE = 2.2
#: nor nearer than this (m): the spot is at the image's bottom edge or under it
MIN_RANGE = 0.35
#: the spot must lie this fraction of the image's width/height inside its border
EDGE_MARGIN = 0.12
#: depth at the spot this much (m) in front of the estimate means something hides it
OCCLUSION_SLACK = 0.15
#: a detection box covers the spot when the spot lies within the box grown by this fraction
#: of its size (at least BOX_GROW_MIN px) on each side: a placement off by the box's own error
BOX_GROW, BOX_GROW_MIN = 0.5, 8.0


@dataclass(frozen=True)
class SpotView:
    """Where a world point falls in one frame: pixel ``(u, v)``, optical depth ``z``, and
    ``depth`` the registered depth measured there (NaN when none)."""

    u: float
    v: float
    z: float
    depth: float


def view_of(frame: RGBDFrame, pose: Pose2D, point) -> SpotView | None:
    """The world ``point`` (x, y, z) seen in ``frame`` taken at base pose ``pose``, or None
    when it lies behind the camera."""
    world_to_optical = invert_transform(camera_to_world(frame.camera_pose, pose))
    u, v, z = project(transform_points(world_to_optical, np.asarray(point, dtype=np.float64)), frame.intrinsics)
    if not z > 1e-6:
        return None
    depth = float("nan")
    ui, vi = int(round(u)), int(round(v))
    h, w = frame.depth.shape[:2]
    if 0 <= ui < w and 0 <= vi < h:
        patch = frame.depth[max(vi - 2, 0):vi + 3, max(ui - 2, 0):ui + 3].astype(np.float64)
        good = patch[np.isfinite(patch) & (patch > 0)]
        if good.size:
            depth = float(np.median(good))
    return SpotView(float(u), float(v), float(z), depth)


def covered(view: SpotView, boxes) -> bool:
    """Whether any box (x1, y1, x2, y2) covers the spot, grown by its own uncertainty."""
    for x1, y1, x2, y2 in boxes:
        gx = max(BOX_GROW * (x2 - x1), BOX_GROW_MIN)
        gy = max(BOX_GROW * (y2 - y1), BOX_GROW_MIN)
        if x1 - gx <= view.u <= x2 + gx and y1 - gy <= view.v <= y2 + gy:
            return True
    return False


def in_plain_view(frame: RGBDFrame, view: SpotView) -> bool:
    """The spot is where the detector would see the object if it were there: well inside the
    image, between MIN_RANGE and MAX_RANGE, with depth at it that is not in front of it."""
    intr = frame.intrinsics
    mu, mv = EDGE_MARGIN * intr.width, EDGE_MARGIN * intr.height
    if not (mu <= view.u <= intr.width - 1 - mu and mv <= view.v <= intr.height - 1 - mv):
        return False
    if not MIN_RANGE <= view.z <= MAX_RANGE:
        return False
    return bool(np.isfinite(view.depth)) and view.depth >= view.z - OCCLUSION_SLACK


class Refuter:
    """Counts, per track, the frames running in which its spot was in plain view and empty."""

    def __init__(self, misses: int = MISSES) -> None:
        if misses < 1:
            raise ValueError(f"misses must be at least 1 frame, got {misses!r}")
        self.misses = int(misses)
        self._count: dict[int, int] = {}

    def check(self, track_id: int, frame: RGBDFrame, pose: Pose2D, point, boxes) -> bool:
        """Fold one frame in for a track; True when the track is now refuted."""
        view = view_of(frame, pose, point)
        if view is None or not in_plain_view(frame, view):
            return False                      # inconclusive: the count stands
        if covered(view, boxes):
            self._count[track_id] = 0
            return False
        self._count[track_id] = n = self._count.get(track_id, 0) + 1
        return n >= self.misses

    def forget(self, track_id: int) -> None:
        self._count.pop(track_id, None)
