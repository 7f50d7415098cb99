"""The way from the stowed arm to a pre-grasp over a table: up while close in, then out.

What found it: grasp trials on 0.3 m tables missed every time; one joint-space
move from stow to the pre-grasp brought the fingers through the table top's
edge and shoved the robot round by 29° (the elbow lagged the other joints).
Here the path's waypoints, reached with every joint slewing at its top speed
and any one of them at half the others', keep the finger tips
behind a table edge 0.235 m ahead of the base until they are above its top,
where the single move does not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fetchd.description import DEFAULT
from fetchd.description.kinematics import gripper_pose
from fetchd.manipulation.ik import TopDownIK
from fetchd.manipulation.poses import named_pose
from fetchd.manipulation.unfold import unfold_path

ARM = DEFAULT.arm
IK = TopDownIK(ARM)
STOW = named_pose(DEFAULT, "stow")
EDGE, TOP = 0.235, 0.33             # a table edge this far ahead of the base centre, its top this high


def tips(q) -> np.ndarray:
    g = gripper_pose(ARM, q)
    grip = ARM.gripper
    return g[:3, 3] + g[:3, 0] * (grip.palm_length + grip.finger_offset + grip.finger_length)


#: per-joint speed, as a share of the fastest, when one joint lags (a heavy elbow under gravity)
LAGS = [None, *ARM.names[1:4]]


def lowest_over_table(waypoints, lagging: str | None = None) -> float:
    """The finger tips' lowest height while over the table (x beyond the edge), from stow through
    ``waypoints``, each joint slewing to each waypoint at its top speed, ``lagging`` at half the
    others' (a position-controlled arm: a joint with less to turn arrives first, a slow one last,
    so the path is no straight line in joint space)."""
    seq = [STOW, *waypoints]
    speed = {n: 0.5 if n == lagging else 1.0 for n in ARM.names}
    low = math.inf
    for a, b in zip(seq, seq[1:]):
        span = max(abs(b[n] - a[n]) / speed[n] for n in ARM.names)
        for s in np.linspace(0.0, span, 121):
            q = {n: a[n] + float(np.clip(b[n] - a[n], -s * speed[n], s * speed[n])) for n in ARM.names}
            p = tips(q)
            if p[0] > EDGE:
                low = min(low, float(p[2]))
    return low


@pytest.mark.parametrize("pre", [(0.40, 0.0, 0.42), (0.36, -0.08, 0.42), (0.33, 0.05, 0.41)])
def test_the_fingers_come_over_a_table_only_above_its_top(pre):
    yaw = math.radians(40)
    path = unfold_path(IK, STOW, pre, yaw)
    assert len(path) > 1
    final = IK.solve(pre, yaw).targets
    assert path[-1] == pytest.approx(final)
    assert all(lowest_over_table(path, lag) > TOP + 0.01 for lag in LAGS)
    assert min(lowest_over_table([final], lag) for lag in LAGS) < TOP, \
        "the peer: one joint-space move clips the table when a joint lags"


def test_a_pre_grasp_close_in_is_reached_directly():
    pre = (0.20, 0.0, 0.40)
    assert unfold_path(IK, STOW, pre, 0.0) == (IK.solve(pre, 0.0).targets,)
