"""Path following: proportional heading control towards the next waypoint.

The follower drives towards the first waypoint not yet reached (within
``waypoint_tolerance``, or already passed along the path). Angular speed is ``heading_gain`` × heading error,
limited to ``max_turn_rate``; with a heading error above
``rotate_in_place_deg`` it turns in place (a diff-drive base sweeping a wide arc
near furniture leaves the cells the planner checked), otherwise it drives at
``cruise_speed`` scaled by the cosine of the error and slowed near the last
waypoint so it stops on it rather than past it. Each update first applies the
reactive depth check: an obstacle in the corridor nearer than
``reactive_stop_dist`` stops the robot and asks for a replan, and the follower
stays stopped until it is given a new path. The caller renews the command every
update; each lasts ``command_duration``, so a navigator that dies leaves a robot
that stops by itself.

After a reactive stop (:meth:`PathFollower.halt_for_obstacle`) the next path starts
by turning in place onto its first leg, to within ALIGN_TOLERANCE, before driving:
the planner keeps the path clear of the inflated obstacles, but driving on while
still turning towards it swings the corridor into the obstacle it just stopped at.
In random world 17 (knobs off) a robot starting beside a table, 27° off its path's
first leg, drove, met the table top's corner at the corridor's edge, stopped, and did
it again 65 times in 30 s.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

from ..drivers.types import Pose2D, wrap_angle
from .commands import Command, stop
from .params import section

#: after a reactive stop, the next path is turned onto to within this (rad) before the robot drives
ALIGN_TOLERANCE = math.radians(8.0)


class PathFollower:
    """``set_path`` then ``update(now, pose, clearance)`` each navigator cycle."""

    def __init__(self, cfg: Mapping) -> None:
        cfg = section(cfg)
        self.gain = cfg.heading_gain
        self.max_turn = cfg.max_turn_rate
        self.cruise = cfg.cruise_speed
        self.tolerance = cfg.waypoint_tolerance
        self.turn_in_place = math.radians(cfg.rotate_in_place_deg)
        self.stop_dist = cfg.reactive_stop_dist
        self.duration = cfg.command_duration
        self._path: list[tuple[float, float]] = []
        self._index = 0
        self._halted: str = "no path"
        self._align_next = False       # a reactive stop came since the last path
        self._aligning = False         # this path starts with a turn in place onto its first leg

    def set_path(self, waypoints: Sequence[tuple[float, float]]) -> None:
        """Follow ``waypoints`` (world x, y), the first usually the robot's own start cell."""
        self._path = [(float(x), float(y)) for x, y in waypoints]
        self._index = 0
        self._halted = "" if self._path else "no path"
        if self._path:
            self._aligning, self._align_next = self._align_next, False

    def clear(self) -> None:
        self.set_path([])

    def halt_for_obstacle(self) -> None:
        """Drop the path after a reactive stop; the next one begins aligned (see the module doc)."""
        self.clear()
        self._align_next = True

    @property
    def remaining(self) -> list[tuple[float, float]]:
        """Waypoints not yet reached."""
        return self._path[self._index:]

    def _passed(self, i: int, pose: Pose2D) -> bool:
        """Waypoint ``i`` is done when within tolerance, or (not the last) when the robot is
        already beyond it along the next leg — so it never turns back for a waypoint it
        overshot or for the start cell it has left."""
        x, y = self._path[i]
        if math.hypot(x - pose.x, y - pose.y) <= self.tolerance:
            return True
        if i + 1 >= len(self._path):
            return False
        nx, ny = self._path[i + 1]
        return (pose.x - x) * (nx - x) + (pose.y - y) * (ny - y) > 0.0

    def update(self, now: float, pose: Pose2D, clearance: float = math.inf) -> Command:
        """The command for this cycle at time ``now`` (the pose is the latest odometry)."""
        if self._halted:
            return stop("stop", self._halted)
        while self._index < len(self._path) and self._passed(self._index, pose):
            self._index += 1
        if self._index >= len(self._path):
            goal = self._path[-1]
            self._halted = "goal reached"
            return stop("reached", "goal reached", goal)
        if clearance < self.stop_dist:
            self._halted = f"obstacle {clearance:.2f} m ahead; waiting for a new path"
            return stop("replan", f"obstacle {clearance:.2f} m ahead (reactive stop)")
        x, y = self._path[self._index]
        error = wrap_angle(math.atan2(y - pose.y, x - pose.x) - pose.theta)
        angular = max(-self.max_turn, min(self.max_turn, self.gain * error))
        if self._aligning:
            if abs(error) > ALIGN_TOLERANCE:
                return Command("drive", 0.0, angular, self.duration,
                               "turning onto the new path before driving (after a reactive stop)")
            self._aligning = False
        if abs(error) > self.turn_in_place:
            return Command("drive", 0.0, angular, self.duration, "turning towards the next waypoint")
        gx, gy = self._path[-1]
        to_goal = math.hypot(gx - pose.x, gy - pose.y)
        linear = min(self.cruise * math.cos(error), to_goal)
        return Command("drive", max(0.0, linear), angular, self.duration,
                       f"waypoint {self._index} of {len(self._path) - 1}")
