"""The mapped-mode approach rules, as a pure state machine with injected time.

Once the target is confirmed, the navigator plans to its estimated position and
follows the path. Depth misregistration and pose lag put that estimate in the
wrong place, so the approach keeps checking the live image: if the target
drifts more than ``drift_stop_px`` off the image centre the robot stops and
turns in place (towards the target, at ``heading_gain`` × its bearing, at
most ``align_turn_rate``) until it is back
within ``drift_resume_px`` — the hysteresis stops it dithering at the threshold
— and then replans from the fresh estimate. The turn servos on the map heading
the sighting puts the target at (the optical axis's heading at capture plus the
target's bearing in that frame, :attr:`Sighting.aim`) against the live pose,
and waits on it for a fresh frame: turning by the last frame's pixel offset
until the next frame arrived, the robot turned past the window by the frame's
age (camera latency plus a frame interval) each time, and swung from one side
to the other for 580 s, 5 m from the banana (random world 2, knobs on).

The approach ends *reached* when the target is within ``standoff`` of the base
origin (an estimate that jumps by more than REPLAN_JUMP on the way is planned
to afresh), and *failed* when no sighting has arrived for
``target_lost_timeout`` (cause ``lost_target``: the navigator restarts from
perception's estimate while it has one, else the job fails, and may continue in
vision mode, see :mod:`.fallback`).

States: ``idle`` (no estimate yet: keep exploring), ``following`` (the navigator
follows a path to :attr:`goal`), ``aligning``, ``reached``, ``failed``. The
actions returned: ``plan`` (stop and plan to ``command.goal`` now), ``follow``
(keep following the current path with the
:class:`~fetchd.navigation.follower.PathFollower`), ``drive`` (the in-place turn
while aligning), ``stop``, ``reached``, ``failed``.
"""

from __future__ import annotations

import math
from typing import Mapping

from ..drivers.types import Pose2D, wrap_angle
from .commands import Command, stop
from .outcome import Cause
from .params import section
from .sighting import Sighting

FOLLOW = Command("follow", reason="following the path")
#: slowest re-centring turn (rad/s), so a target just outside the window is still reached
MIN_ALIGN_RATE = 0.08
#: a re-centring turn on a sighting's map heading stops within this share of ``drift_resume_px``
#: of it and waits for a fresh frame to say whether the target is centred
AIM_SHARE = 0.5
#: an estimate that moves this far (m) between sightings is a different place (perception
#: withdrew one estimate for another, see fetchd.perception.refutation): plan to it afresh
#: rather than finish a path to where the target is not
REPLAN_JUMP = 0.3


class Approach:
    """``update(now, pose, sighting)`` each navigator cycle; ``sighting`` is None when none is new."""

    def __init__(self, cfg: Mapping) -> None:
        cfg = section(cfg)
        self.standoff = cfg.standoff
        self.drift_stop = cfg.drift_stop_px
        self.drift_resume = cfg.drift_resume_px
        self.turn_rate = cfg.align_turn_rate
        self.gain = cfg.heading_gain
        self.lost_timeout = cfg.target_lost_timeout
        self.duration = cfg.command_duration
        self.state = "idle"
        self.goal: tuple[float, float] | None = None
        self.last: Sighting | None = None
        self.reason = ""
        self.cause: Cause | None = None
        self.aim: float | None = None      # the map heading the latest sighting puts the target at

    def update(self, now: float, pose: Pose2D, sighting: Sighting | None) -> Command:
        if self.state in ("reached", "failed"):
            return stop(self.state, self.reason, self.goal, self.cause)
        jump = 0.0
        if sighting is not None:
            self.last = sighting
            self.aim = sighting.aim
            if sighting.world is not None:
                if self.goal is not None:
                    jump = math.hypot(sighting.world[0] - self.goal[0], sighting.world[1] - self.goal[1])
                self.goal = sighting.world
        if self.last is None:
            return stop("stop", "no sighting of the target yet; keep exploring")
        if now - self.last.stamp > self.lost_timeout:
            return self._end("failed", f"target not seen for {now - self.last.stamp:.1f} s "
                                       f"(limit {self.lost_timeout:g} s)", Cause.LOST_TARGET)
        if self.goal is not None and math.hypot(self.goal[0] - pose.x, self.goal[1] - pose.y) <= self.standoff:
            return self._end("reached", f"target within the {self.standoff:g} m standoff")
        offset = self.last.offset_px
        fresh = sighting is not None
        if self.state == "aligning":
            if fresh and abs(offset) <= self.drift_resume:
                self.state = "following"
                return stop("plan", f"target re-centred ({offset:+.0f} px); replanning", self.goal)
            return self._turn(offset, pose)
        if fresh and abs(offset) > self.drift_stop:
            self.state = "aligning"
            return self._turn(offset, pose)
        if jump > REPLAN_JUMP and self.state == "following":
            return stop("plan", f"target estimate moved {jump:.2f} m; replanning", self.goal)
        if self.state == "idle":
            if self.goal is None:
                return stop("stop", "target seen but not localised yet")
            self.state = "following"
            return stop("plan", "target confirmed; planning the approach", self.goal)
        return FOLLOW

    def request_replan(self) -> None:
        """The path in hand is spent or blocked (the follower said ``reached`` short of the
        standoff, or ``replan``): the next update plans again from the latest estimate."""
        if self.state == "following":
            self.state = "idle"

    def _turn(self, offset: float, pose: Pose2D) -> Command:
        """The re-centring turn: towards the latest sighting's map heading when it has one (the
        module docstring says why), else by its bearing in the image. Proportional, up to
        align_turn_rate: a fixed rate turned past the re-centred window between two frames, and
        the robot swung from side to side (seen in the simulator)."""
        if self.aim is not None:
            error = wrap_angle(self.aim - pose.theta)
            if abs(error) <= math.atan2(AIM_SHARE * self.drift_resume, self.last.fx):
                return stop("stop", f"target {offset:+.0f} px off centre when last seen; turned onto its "
                                    "bearing, waiting for a fresh frame")
            rate = min(self.turn_rate, max(MIN_ALIGN_RATE, self.gain * abs(error)))
            return Command("drive", 0.0, math.copysign(rate, error), self.duration, f"target {offset:+.0f} px "
                           f"off centre; turning {math.degrees(error):+.0f} deg to re-centre")
        rate = min(self.turn_rate, max(MIN_ALIGN_RATE, self.gain * abs(self.last.bearing)))
        angular = -math.copysign(rate, offset)
        return Command("drive", 0.0, angular, self.duration,
                       f"target {offset:+.0f} px off centre; turning to re-centre")

    def _end(self, state: str, reason: str, cause: Cause | None = None) -> Command:
        self.state, self.reason, self.cause = state, reason, cause
        return stop(state, reason, self.goal, cause)
