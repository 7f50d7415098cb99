"""The way to the pre-grasp: up while close in, then out along a straight line.

Why: one joint-space move from the stowed (or carry) pose to the pre-grasp
lets every joint run at its own speed, and the gripper's path swings down and
forward on the way. Over the floor that clears a lying banana; over a 0.3 m
table the fingers came through the table top's edge and shoved the whole
robot round by 29° before the descent began (grasp trials on tables: every
attempt a miss, the banana 17 cm off the fingers by the robot's own frame).
So the arm first rises to a *ready* point close in over the body's front —
through a few interpolated joint waypoints, so the controller follows the
joint-space line, along which the fingers stay behind the bumper until they
are high — and then goes out to the pre-grasp along a straight line.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

from .ik import TopDownIK, Unreachable

#: the ready point lies this far (m) from the waist axis towards the object ...
READY_RADIUS = 0.12
#: ... as high as the arm reaches there, trying these heights (m) from the top
READY_HEIGHTS = (0.44, 0.42, 0.40, 0.38)
#: a pre-grasp this near the ready point's radius (m) is reached directly
DIRECT_WITHIN = 0.06
#: joint-space waypoints from the current pose up to the ready point
UP_STEPS = 4
#: waypoints on the straight line from the ready point out to the pre-grasp
OUT_STEPS = 6


def unfold_path(ik: TopDownIK, current: Mapping[str, float], pre: Sequence[float],
                yaw: float) -> tuple[Mapping[str, float], ...]:
    """Joint-target waypoints from the arm's ``current`` angles to the pre-grasp ``pre``
    (x, y, z in ``base_link``) with the fingers at ``yaw``.

    Falls back to ``pre`` alone when it is close in already or when no ready point on its
    bearing is reachable; raises :class:`~.ik.Unreachable` only for ``pre`` itself.
    """
    px, py, pz = (float(v) for v in pre)
    final = ik.solve((px, py, pz), yaw)
    ox, oy = ik.origin[0], ik.origin[1]
    if math.hypot(px - ox, py - oy) <= READY_RADIUS + DIRECT_WITHIN:
        return (final.targets,)
    bearing = math.atan2(py - oy, px - ox)
    rx, ry = ox + READY_RADIUS * math.cos(bearing), oy + READY_RADIUS * math.sin(bearing)
    for rz in READY_HEIGHTS:
        try:
            out = ik.straight_line((rx, ry, rz), (px, py, pz), yaw, OUT_STEPS)
        except Unreachable:
            continue
        ready = out[0].targets
        names = [n for n in ready if n in current]
        up = tuple({n: float(current[n]) + (ready[n] - float(current[n])) * k / UP_STEPS for n in names}
                   for k in range(1, UP_STEPS))
        return up + tuple(s.targets for s in out)
    return (final.targets,)
