"""The arm's named poses: ``stow``, ``carry`` and ``handover``, from the robot description.

Why computed and not a table of angles: each pose is defined by what it is
for, and the description's geometry and limits decide the angles, so a
different arm gets poses that mean the same thing.

* ``stow`` — folded over the base (the WidowX "sleep" pose the simulator and
  the fake arm start in), clamped to the limits: nothing sticks out while the
  robot drives.
* ``carry`` — pointing down with the grasp point ``carry_height`` above the
  floor beside the body, on the left (the waist turned a quarter turn), as
  near the body as the arm allows with its joints well inside their limits: a
  held object stays inside the footprint and in the camera's view (the head
  pans to it for the between-the-fingers check), and it does not hang between
  the camera and the place it was taken from, which the "moved" check looks at.
* ``handover`` — the gripper level and pointing forward, its grasp point as
  near :data:`HANDOVER_HEIGHT` as the arm reaches (for a person to take the
  object from), as far out as that height allows.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Mapping

import numpy as np

from ..description import RobotDescription, grasp_pose
from ..description.kinematics import arm_link_poses, gripper_pose
from .ik import TopDownIK, Unreachable

POSE_NAMES = ("stow", "carry", "handover")
#: the folded pose every built-in arm driver starts in, radians (clamped to the limits)
STOW = {"waist": 0.0, "shoulder": -1.80, "elbow": 1.55, "wrist_pitch": 0.80, "wrist_roll": 0.0}
#: the height a person takes an object from, m (the issue's "about 0.9 m")
HANDOVER_HEIGHT = 0.9
#: the carry pose keeps every joint at least this far (rad) from its limits
CARRY_MARGIN = 0.3
#: nearest the carry point may come to the waist axis, sideways, m
CARRY_MIN_SIDE = 0.14


class PoseError(ValueError):
    """A pose name that does not exist, or one this arm cannot take."""


def named_pose(description: RobotDescription, name: str, carry_height: float = 0.30) -> dict[str, float]:
    """Joint targets for ``name`` (one of :data:`POSE_NAMES`); raises :class:`PoseError`."""
    if name not in POSE_NAMES:
        raise PoseError(f"arm pose {name!r}: must be one of {', '.join(POSE_NAMES)}")
    if name == "stow":
        return _clamped(description, STOW)
    if name == "carry":
        return dict(_carry(description, round(float(carry_height), 4)))
    return dict(_handover(description))


def _clamped(description: RobotDescription, angles: Mapping[str, float]) -> dict[str, float]:
    out = {}
    for j in description.arm.joints:
        lo, hi = j.limit.lower, j.limit.upper
        out[j.name] = min(max(float(angles.get(j.name, 0.0)), lo), hi)
    return out


@lru_cache(maxsize=16)
def _carry(description: RobotDescription, height: float) -> tuple[tuple[str, float], ...]:
    ik = TopDownIK(description.arm)
    waist_x = description.arm.mount[0]
    best = None
    for k in range(40):
        side = CARRY_MIN_SIDE + 0.01 * k
        try:
            sol = ik.solve((waist_x, side, height), 0.0)
        except Unreachable:
            continue
        if sol.margin >= CARRY_MARGIN:
            return tuple(sol.targets.items())
        if best is None or sol.margin > best.margin:
            best = sol
    if best is None:
        raise PoseError(f"carry pose: no top-down pose at a height of {height:.2f} m is reachable; "
                        "lower manipulation.carry_height")
    return tuple(best.targets.items())


@lru_cache(maxsize=4)
def _handover(description: RobotDescription) -> tuple[tuple[str, float], ...]:
    """A grid search over shoulder and elbow with the wrist pitched to keep the gripper level."""
    arm = description.arm
    names = arm.names
    lim = {j.name: j.limit for j in arm.joints}
    best = None
    for shoulder in np.linspace(lim[names[1]].lower, lim[names[1]].upper, 45):
        for elbow in np.linspace(lim[names[2]].lower, lim[names[2]].upper, 45):
            q = {names[0]: 0.0, names[1]: float(shoulder), names[2]: float(elbow), names[3]: 0.0, names[4]: 0.0}
            # level: the wrist pitch cancels the two pitches before it (all three about the same axis)
            q[names[3]] = -(q[names[1]] + q[names[2]])
            if not lim[names[3]].contains(q[names[3]]):
                continue
            t = grasp_pose(arm, q)
            if t[0, 0] < math.cos(math.radians(10)):   # not level and forward
                continue
            x, z = float(t[0, 3]), float(t[2, 3])
            if x < 0.15:
                continue
            score = (round(abs(z - HANDOVER_HEIGHT), 2), -x)
            if best is None or score < best[0]:
                best = (score, q)
    if best is None:
        raise PoseError("handover pose: this arm has no level, forward pose")
    return tuple(best[1].items())


def pose_height(description: RobotDescription, targets: Mapping[str, float]) -> tuple[float, float, float]:
    """The grasp point (x, y, z) in the base frame for ``targets`` (for status and tests)."""
    t = grasp_pose(description.arm, dict(targets))
    return (float(t[0, 3]), float(t[1, 3]), float(t[2, 3]))


def arm_top(description: RobotDescription, targets: Mapping[str, float]) -> float:
    """The highest point of the arm at ``targets`` (its joints and finger tips), m above the floor:
    what depth above the body may be the arm itself."""
    arm = description.arm
    q = dict(targets)
    g = gripper_pose(arm, q)
    grip = arm.gripper
    tips = g[:3, 3] + g[:3, 0] * (grip.palm_length + grip.finger_offset + grip.finger_length)
    return float(max(max(t[2, 3] for t in arm_link_poses(arm, q).values()), g[2, 3], tips[2]))
