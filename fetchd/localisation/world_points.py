"""Keyframes' points in the map frame, cached per keyframe at the pose they were placed at.

Why: every keyframe's match builds its field from the union of up to
``submap_keyframes + submap_near_keyframes`` keyframes' points in the map
frame, and placing each keyframe's points and normals anew (two small
transforms per keyframe, Python-bound) cost about as much as the field itself.
Between two keyframes the pose graph moves only the last few (a loop closure
moves them all), so a keyframe's placed points are kept with the exact pose
they were placed at and reused while its pose is unchanged: the union is the
same arrays :func:`.keyframes.union` would give, bit for bit.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from ..drivers.types import Pose2D
from .keyframes import Keyframe
from .se2 import transform_points

#: keyframes whose placed points are kept (least recently used dropped first)
DEFAULT_CAPACITY = 256


class WorldPoints:
    """The map-frame points, normals and line flags of keyframes, each placed once per pose."""

    def __init__(self, capacity: int = DEFAULT_CAPACITY) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1 keyframe, got {capacity}")
        self.capacity = int(capacity)
        self._placed: OrderedDict[int, tuple[Pose2D, np.ndarray, np.ndarray]] = OrderedDict()
        #: placements made and reused, for tests and the bench
        self.placed = 0
        self.reused = 0

    def union(self, keyframes: list[Keyframe]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points (N, 2), unit normals (N, 2) and line flags (N,) of ``keyframes`` in the map frame, in
        their order (as :func:`.keyframes.union` gives them)."""
        if not keyframes:
            return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=bool)
        pts, nrm = [], []
        for kf in keyframes:
            entry = self._placed.get(kf.id)
            if entry is not None and entry[0] == kf.pose:
                self._placed.move_to_end(kf.id)
                self.reused += 1
            else:
                entry = (kf.pose, transform_points(kf.pose, kf.points),
                         transform_points(Pose2D(0.0, 0.0, kf.pose.theta), kf.normals))
                self._placed[kf.id] = entry
                self._placed.move_to_end(kf.id)
                self.placed += 1
            pts.append(entry[1])
            nrm.append(entry[2])
        while len(self._placed) > self.capacity:
            self._placed.popitem(last=False)
        return np.concatenate(pts), np.concatenate(nrm), np.concatenate([kf.planar for kf in keyframes])
