"""The stall watch: motion commanded, none made — the robot is wedged.

The reactive check looks along the forward corridor only, so a base whose
side catches a door frame while it turns, or whose corner rides onto a chair
leg, can be told to drive for ever while it stays put: no reactive stop
fires, the follower keeps renewing its command, and a ``goto`` or ``home`` has
no other clock (seen in the simulator as homes that timed out in a doorway).
:class:`StallWatch` notices: while every command asks for motion, if the pose
has moved less than ``stall_distance`` and turned less than
``stall_angle_deg`` in ``stall_time`` seconds, it reports a stall once; the
navigator then backs up and replans as after a reactive stop. Any command that
asks for no motion (a stop, a plan) restarts the watch. Time is injected.
"""

from __future__ import annotations

import math
from typing import Any

from ..drivers.types import Pose2D, wrap_angle
from .params import section

#: a drive command slower than these asks for no motion
MIN_LINEAR = 0.02
MIN_ANGULAR = 0.05


class StallWatch:
    """``commanded(now, linear, angular, pose)`` per applied command; True once per stall."""

    def __init__(self, cfg: Any) -> None:
        cfg = section(cfg)
        self.time = cfg.stall_time
        self.distance = cfg.stall_distance
        self.angle = math.radians(cfg.stall_angle_deg)
        self._since: float | None = None
        self._anchor: Pose2D | None = None

    def reset(self) -> None:
        self._since = None
        self._anchor = None

    def commanded(self, now: float, linear: float, angular: float, pose: Pose2D) -> bool:
        """Note a command applied at ``now`` with the robot at ``pose``; True when it has been
        asked to move for ``stall_time`` without moving (the watch then restarts)."""
        if self.time <= 0.0 or (abs(linear) < MIN_LINEAR and abs(angular) < MIN_ANGULAR):
            self.reset()
            return False
        anchor = self._anchor
        if anchor is None or self._since is None:
            self._since, self._anchor = now, pose
            return False
        if (math.hypot(pose.x - anchor.x, pose.y - anchor.y) >= self.distance
                or abs(wrap_angle(pose.theta - anchor.theta)) >= self.angle):
            self._since, self._anchor = now, pose
            return False
        if now - self._since >= self.time:
            self.reset()
            return True
        return False
