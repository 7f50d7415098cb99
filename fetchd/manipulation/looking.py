"""Where to point the head, and where things are in the image: pure geometry for the grasp job.

Why the head is aimed by the description and not by a fixed angle: after the
approach the object may lie anywhere from the floor beside the bumper to a
table top half a metre off; the tilt that puts a base-frame point on the image's
middle row follows from the head's kinematics (:func:`fetchd.description.camera_in_base`)
by a bisection, since the point's image row only grows as the head tilts up.
The gripper's image box (for the between-the-fingers check) is its finger
region from the arm's forward kinematics, projected with the frame's camera pose.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from ..description import RobotDescription, camera_in_base, grasp_pose
from ..drivers.types import Intrinsics, Pose2D
from ..perception.geometry import box_point, invert_transform, project, transform_points

#: tilts tried in turn when the target is not in view, radians (negative looks down)
SWEEP_TILTS = (-0.6, -0.9, -0.35, -1.15)


def head_pan_towards(description: RobotDescription, point: Sequence[float]) -> float:
    """The pan (within the head's limits) that turns the camera towards ``point`` (base frame):
    the bearing from the pan axis."""
    head = description.head
    ox, oy = head.pan.origin[0], head.pan.origin[1]
    pan = math.atan2(float(point[1]) - oy, float(point[0]) - ox)
    return min(max(pan, head.pan.limit.lower), head.pan.limit.upper)


def look_tilt(description: RobotDescription, point: Sequence[float], pan: float = 0.0) -> float:
    """The tilt (within the head's limits) that puts ``point`` (base frame) on the image's middle row."""
    head = description.head
    lo, hi = head.tilt.limit.lower, head.tilt.limit.upper
    p = np.asarray(point, dtype=np.float64)

    def row(tilt: float) -> float:
        opt = transform_points(invert_transform(camera_in_base(head, pan, tilt)), p)
        return math.atan2(opt[1], opt[2]) if opt[2] > 1e-6 else math.copysign(math.pi, opt[1])

    if row(lo) >= 0.0:
        return lo    # below the view even looking fully down: as far down as it goes
    if row(hi) <= 0.0:
        return hi
    for _ in range(40):
        mid = (lo + hi) / 2
        if row(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def world_to_base(pose: Pose2D, xyz: Sequence[float]) -> tuple[float, float, float]:
    """A world point in the base frame of a robot at ``pose``."""
    dx, dy = float(xyz[0]) - pose.x, float(xyz[1]) - pose.y
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    z = float(xyz[2]) if len(xyz) > 2 else 0.0
    return (c * dx + s * dy, -s * dx + c * dy, z)


def detection_point(depth: np.ndarray, box, intr: Intrinsics, camera_pose: np.ndarray):
    """The base-frame point of a detection box's object (its robust depth), or None without depth."""
    found = box_point(depth, box, intr)
    if found is None:
        return None
    point, _ = found
    return tuple(float(v) for v in transform_points(np.asarray(camera_pose, dtype=np.float64), point))


def gripper_box(description: RobotDescription, joints: Mapping[str, float], camera_pose: np.ndarray,
                intr: Intrinsics, opening: float, below: float = 0.08) -> tuple[float, float, float, float] | None:
    """The image box (px) of the region between the fingers and under them, ``below`` metres
    down from the pads (where a held object hangs); None when it is not in front of the camera."""
    g = description.arm.gripper
    tool = grasp_pose(description.arm, dict(joints))
    half_open = opening / 2 + g.finger_thickness
    half_len = g.finger_length / 2 + 0.01
    corners = []
    for a in (-half_len, half_len):          # along the fingers (the tool's x: pointing down when top-down)
        for b in (-half_open, half_open):     # across them (the closing axis, the tool's y)
            for c in (-g.finger_height, g.finger_height):
                corners.append(tool[:3, 3] + tool[:3, 0] * a + tool[:3, 1] * b + tool[:3, 2] * c)
    pts = np.asarray(corners)
    down = pts.copy()
    down[:, 2] -= below
    pts = np.vstack([pts, down])
    u, v, z = project(transform_points(invert_transform(np.asarray(camera_pose, dtype=np.float64)), pts), intr)
    ok = np.isfinite(u) & (z > 0.05)
    if ok.sum() < 4:
        return None
    x1, x2 = float(np.clip(u[ok].min(), 0, intr.width - 1)), float(np.clip(u[ok].max(), 0, intr.width - 1))
    y1, y2 = float(np.clip(v[ok].min(), 0, intr.height - 1)), float(np.clip(v[ok].max(), 0, intr.height - 1))
    if x2 - x1 < 2 or y2 - y1 < 2:
        return None
    return (x1, y1, x2, y2)
