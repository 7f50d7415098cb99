"""Wheel slip from the scan alone: did the robot move at all between two keyframes?

Why a test of its own: a wedged base (a caster on a chair leg, a corner on a
door frame) keeps turning its wheels, so odometry runs on — in the simulator a
base caught after a turn "spun" through a full turn and drove 0.5 m while it
stood still for a minute. The map match cannot catch this: it searches around
the odometry prediction, finds the true pose at its window's edge and refuses,
and the keyframes placed by odometry then smear the very submap the next match
is made against, so every later match fits everywhere. A robot that has not
moved sees the same scan point for point, which needs no map: if the new
keyframe's scan (robot frame) lies on the last one's almost everywhere where it
is (``overlap`` at the identity), and clearly less so where the wheels say the
robot went, the robot stood still and the wheels slipped.

Measured on the simulator's recorded keyframe pairs (17 episodes, 2,600 pairs,
knobs off and on): while moving, the identity overlap never exceeded 0.72, and
never beat the odometry step's by more than 0.09; while wedged it was 0.84–1.00,
against about 0.5 at the wheels' step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..drivers.types import Pose2D
from .se2 import transform_points


def overlap(reference: np.ndarray | cKDTree, points: np.ndarray, pose: Pose2D, distance: float) -> float:
    """The fraction of ``points`` (their own frame, placed at ``pose`` in the reference's frame) lying
    within ``distance`` of a ``reference`` point (an array, or its k-d tree when asked more than
    once); 0 for empty input."""
    tree = reference if isinstance(reference, cKDTree) else cKDTree(np.asarray(reference).reshape(-1, 2))
    if tree.n == 0 or len(points) == 0:
        return 0.0
    d, _ = tree.query(transform_points(pose, points), distance_upper_bound=distance)
    return float(np.mean(d <= distance))


@dataclass(frozen=True)
class Stillness:
    """The test's verdict on one keyframe step: the two overlaps, and whether it is a slip."""

    at_rest: float          # overlap with the robot where it was
    at_odometry: float      # overlap with the robot where the wheels put it
    slipped: bool


def stood_still(last_scan: np.ndarray, scan: np.ndarray, step: Pose2D, *, distance: float,
                min_overlap: float, margin: float, min_points: int) -> Stillness:
    """Whether ``scan`` shows the robot where ``last_scan`` was taken, although odometry moved it by
    ``step``: its overlap at rest reaches ``min_overlap`` and beats the overlap at ``step`` by
    ``margin`` (a scene that looks the same after the move — along a corridor — decides nothing).
    ``min_overlap <= 0`` turns the test off; scans under ``min_points`` are not judged."""
    if min_overlap <= 0.0 or len(scan) < min_points or len(last_scan) < min_points:
        return Stillness(0.0, 0.0, False)
    tree = cKDTree(last_scan)
    rest = overlap(tree, scan, Pose2D(), distance)
    if rest < min_overlap:
        return Stillness(rest, 0.0, False)
    moved = overlap(tree, scan, step, distance)
    return Stillness(rest, moved, rest - moved >= margin)
