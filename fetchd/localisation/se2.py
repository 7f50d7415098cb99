"""Planar rigid-body algebra on :class:`~fetchd.drivers.types.Pose2D`: compose, invert, relate, apply.

The algebra itself is :class:`~fetchd.drivers.types.Pose2D`'s (``compose``,
``inverse``, ``relative_to``); these functions name it the way the localiser's
formulas read. Why a module: the localiser chains frames constantly (map <- keyframe <- robot,
map <- odom), and one written-out convention keeps every caller from
re-deriving it. ``compose(a, b)`` is ``a ∘ b`` (``b`` expressed in ``a``'s
frame); ``between(a, b)`` is ``a⁻¹ ∘ b``, the pose of ``b`` seen from ``a``.
Headings are wrapped to [-π, π) like everywhere else in fetchd.
"""

from __future__ import annotations

import math

import numpy as np

from ..drivers.types import Pose2D

IDENTITY = Pose2D(0.0, 0.0, 0.0)


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """``a ∘ b``: the pose ``b`` (given in ``a``'s frame) in ``a``'s parent frame."""
    return a.compose(b)


def inverse(a: Pose2D) -> Pose2D:
    """``a⁻¹``: the parent frame seen from ``a``."""
    return a.inverse()


def between(a: Pose2D, b: Pose2D) -> Pose2D:
    """``a⁻¹ ∘ b``: ``b`` in ``a``'s frame (the relative motion from ``a`` to ``b``)."""
    return b.relative_to(a)


def transform_points(pose: Pose2D, points: np.ndarray) -> np.ndarray:
    """Points (N, 2) given in ``pose``'s frame, in its parent frame (a new float64 array)."""
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    out = np.empty_like(pts)
    out[:, 0] = c * pts[:, 0] - s * pts[:, 1] + pose.x
    out[:, 1] = s * pts[:, 0] + c * pts[:, 1] + pose.y
    return out


def is_finite(pose: Pose2D) -> bool:
    return math.isfinite(pose.x) and math.isfinite(pose.y) and math.isfinite(pose.theta)


def require_pose(pose: Pose2D, what: str) -> Pose2D:
    """``pose`` if it is a finite :class:`Pose2D`, else a ``ValueError`` naming ``what``."""
    if not isinstance(pose, Pose2D):
        raise ValueError(f"{what} must be a Pose2D, got {type(pose).__name__}")
    if not is_finite(pose):
        raise ValueError(f"{what} must be finite, got {pose}")
    return pose


def require_points(points: np.ndarray, what: str = "points") -> np.ndarray:
    """``points`` as a float64 (N, 2) array; a ``ValueError`` for another shape or non-finite values.

    An empty array (nothing in view) of shape (0,) or (0, 2) is allowed.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.size == 0:
        return np.zeros((0, 2))
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"{what} must be an (N, 2) array of x, y in metres, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        bad = int(np.count_nonzero(~np.isfinite(pts).all(axis=1)))
        raise ValueError(f"{what} must be finite; {bad} of {len(pts)} rows hold NaN or inf "
                         "(drop unknown depth before making the scan)")
    return pts
