"""Keyframes: the scans the map is remembered by, each at its odometry pose and its corrected pose.

Why keep them: matching needs a map of what was seen recently (the union of
the last keyframes' points), a loop closure needs what was seen long ago, and
after a loop closure the navigator re-renders its grid from the keyframes at
their corrected poses, so walls are drawn once. Points are kept in the robot
frame (thinned), so a corrected pose moves them with it at no cost.

Each keyframe also carries its points' normals (sign-free) and whether each
lies on a line, estimated once from its own scan, so building a submap's field
does not estimate them again.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..drivers.types import Pose2D
from .likelihood import estimate_normals
from .se2 import between, transform_points


@dataclass(frozen=True)
class Keyframe:
    """One keyframe: ``odom`` as wheel odometry had it at ``stamp``, ``pose`` in the map frame as the
    pose graph last had it, ``points`` the scan in the robot frame (N, 2), thinned."""

    id: int
    stamp: float
    odom: Pose2D
    pose: Pose2D
    points: np.ndarray
    normals: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))
    planar: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, dtype=bool))

    @classmethod
    def make(cls, id: int, stamp: float, odom: Pose2D, pose: Pose2D, points: np.ndarray,
             normal_radius: float) -> "Keyframe":
        """A keyframe over thinned ``points``, with their normals estimated within ``normal_radius``."""
        pts = np.array(points, dtype=np.float64).reshape(-1, 2)
        if len(pts):
            normals, planar = estimate_normals(pts, normal_radius)
        else:
            normals, planar = np.zeros((0, 2)), np.zeros(0, dtype=bool)
        for a in (pts, normals, planar):
            a.setflags(write=False)
        return cls(id, float(stamp), odom, pose, pts, normals, planar)

    def moved_to(self, pose: Pose2D) -> "Keyframe":
        """This keyframe at a new corrected pose (the points are shared, read-only)."""
        return replace(self, pose=pose)

    def world_points(self) -> np.ndarray:
        """The points in the map frame at the corrected pose."""
        return transform_points(self.pose, self.points)


def union(keyframes: list[Keyframe], frame: Pose2D | None = None):
    """Points, normals and line flags of ``keyframes`` together, in the map frame, or in ``frame``
    (a pose in the map frame) when given."""
    if not keyframes:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=bool)
    pts, nrm = [], []
    for kf in keyframes:
        pose = kf.pose if frame is None else between(frame, kf.pose)
        pts.append(transform_points(pose, kf.points))
        nrm.append(transform_points(Pose2D(0.0, 0.0, pose.theta), kf.normals))
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate([kf.planar for kf in keyframes])
