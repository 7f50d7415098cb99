"""One arm move: waypoints (and a gripper target) sent through the control loop until they arrive.

Why through :class:`~fetchd.control.robot.Robot` and not the driver: every arm
and gripper command then goes through the control loop's limits, deadlines and
e-stop like base motion — the robot validates each target against the arm's
limits, forwards it each tick with a two-tick driver deadline, and clears it on
an e-stop or fault, so the arm holds within two ticks. A move renews its
command every cycle with a short duration (``command_duration``): a job that
stalls leaves an arm that stops on its own.

A move is done when each joint is within ``joint_tolerance`` of its last
waypoint and the gripper within ``aperture_tolerance`` of its target — or,
for a gripper closing on an object, when its aperture has stopped changing
for ``settle_time`` (the object holds the fingers apart). An arm that stops
short of a waypoint for ``settle_time`` is *blocked*; one that has not
arrived after ``move_timeout`` has *timed out*. Intermediate waypoints are
passed at a looser tolerance (three times), so a descent is one smooth line
rather than a stop at every step.

The command sent is not the waypoint itself but a setpoint that travels to it from
where the arm stood when the waypoint became current, at ``max_joint_speed`` for
the joint that moves most (the others in proportion, so all arrive together). A
servo told to go straight to a target a quarter turn away swings at its own top
speed: in the simulator a drop into a bin swung the waist 75° in 0.4 s with the
object held, and the reaction skidded the base 18° round on its wheels, which
the wheel odometry never saw: the drop point swung some 0.13 m sideways and the
map took the wheels' word for the heading.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ..drivers.types import GripperState, JointState

#: intermediate waypoints count as passed at this many joint tolerances
PASS_FACTOR = 3.0


class Progress(str, enum.Enum):
    MOVING = "moving"
    DONE = "done"
    BLOCKED = "blocked"
    TIMEOUT = "timeout"


@dataclass
class ArmMove:
    """A sequence of joint-target waypoints and/or a gripper target, and how far it has got."""

    name: str                                  # what the move is for ("pre_grasp", "descend", ...)
    waypoints: tuple[Mapping[str, float], ...]
    aperture: float | None = None
    settle_gripper: bool = False               # closing on an object: stopping short is arriving
    started: float | None = None
    index: int = 0
    _last_q: tuple[float, ...] | None = None
    _last_a: float | None = None
    _still_since: float | None = None
    _gripper_still_since: float | None = None
    _segment: tuple[int, dict, float] | None = None    # (waypoint index, where the arm stood, when)

    def targets(self) -> Mapping[str, float] | None:
        return self.waypoints[self.index] if self.waypoints else None

    def setpoint(self, now: float, joints: Mapping[str, float], max_speed: float) -> Mapping[str, float] | None:
        """The command for this cycle: the current waypoint, or with ``max_speed`` (rad/s) > 0
        the point on the way to it from where the arm stood (``joints``) when it became
        current, reached at that speed by the joint with the farthest to go."""
        target = self.targets()
        if target is None or max_speed <= 0:
            return target
        if self._segment is None or self._segment[0] != self.index:
            start = {n: float(joints.get(n, v)) for n, v in target.items()}
            start = {n: (v if math.isfinite(v) else float(target[n])) for n, v in start.items()}
            self._segment = (self.index, start, now)
        _, start, t0 = self._segment
        span = max((abs(float(target[n]) - start[n]) for n in target), default=0.0)
        if span <= 1e-9:
            return target
        k = min(1.0, max_speed * (now - t0) / span)
        return {n: start[n] + k * (float(target[n]) - start[n]) for n in target}

    def to_dict(self) -> dict:
        return {"move": self.name, "waypoint": self.index, "waypoints": len(self.waypoints),
                "aperture": self.aperture}


class MoveRunner:
    """Sends an :class:`ArmMove`'s commands and judges its progress from the arm's readings."""

    def __init__(self, robot: Any, cfg: Any) -> None:
        self.robot = robot
        self.cfg = cfg

    def send(self, move: ArmMove, now: float | None = None, joints: JointState | None = None) -> None:
        """(Re)issue the current waypoint's setpoint (:meth:`ArmMove.setpoint`; the waypoint itself
        without ``now`` and ``joints``) and the gripper target; raises CommandRejected from the robot."""
        speed = float(getattr(self.cfg, "max_joint_speed", 0.0) or 0.0)
        if now is not None and joints is not None:
            targets = move.setpoint(now, joints.as_dict(), speed)
        else:
            targets = move.targets()
        if targets is not None:
            self.robot.move_arm(dict(targets), self.cfg.command_duration, source="manipulation")
        if move.aperture is not None:
            self.robot.set_gripper(move.aperture, self.cfg.command_duration, source="manipulation")

    def update(self, move: ArmMove, now: float, joints: JointState, gripper: GripperState) -> Progress:
        """Advance ``move`` on this cycle's readings; the caller sends it again while MOVING."""
        if move.started is None:
            move.started = now
        arm_done = self._arm_progress(move, now, joints)
        grip_done = self._gripper_progress(move, now, gripper)
        if arm_done is Progress.DONE and grip_done is Progress.DONE:
            return Progress.DONE
        if Progress.BLOCKED in (arm_done, grip_done):
            return Progress.BLOCKED
        if now - move.started > self.cfg.move_timeout:
            return Progress.TIMEOUT
        return Progress.MOVING

    # -- the arm -------------------------------------------------------------------------
    def _arm_progress(self, move: ArmMove, now: float, joints: JointState) -> Progress:
        if not move.waypoints:
            return Progress.DONE
        q = joints.as_dict()
        tol = self.cfg.joint_tolerance
        last = len(move.waypoints) - 1
        while move.index < last and _error(q, move.waypoints[move.index]) <= PASS_FACTOR * tol:
            move.index += 1
            move._still_since = None
        error = _error(q, move.waypoints[move.index])
        if move.index == last and error <= tol:
            return Progress.DONE
        position = tuple(q.get(n, math.nan) for n in move.waypoints[move.index])
        if move._last_q is not None and _moved(position, move._last_q) < tol / 4:
            if move._still_since is None:
                move._still_since = now
            elif now - move._still_since >= max(self.cfg.settle_time, 2 * self.cfg.command_duration):
                # stopped short: near enough at the last waypoint (a loaded joint's droop), else blocked
                if move.index == last and error <= PASS_FACTOR * tol:
                    return Progress.DONE
                return Progress.BLOCKED
        else:
            move._still_since = None
        move._last_q = position
        return Progress.MOVING

    # -- the gripper -----------------------------------------------------------------------
    def _gripper_progress(self, move: ArmMove, now: float, gripper: GripperState) -> Progress:
        if move.aperture is None:
            return Progress.DONE
        a = gripper.aperture
        if not math.isfinite(a):
            return Progress.MOVING
        if abs(a - move.aperture) <= self.cfg.aperture_tolerance:
            return Progress.DONE
        if move._last_a is not None and abs(a - move._last_a) < self.cfg.aperture_tolerance / 3:
            if move._gripper_still_since is None:
                move._gripper_still_since = now
            elif now - move._gripper_still_since >= self.cfg.settle_time:
                return Progress.DONE if move.settle_gripper else Progress.BLOCKED
        else:
            move._gripper_still_since = None
        move._last_a = a
        return Progress.MOVING


def _error(q: Mapping[str, float], targets: Mapping[str, float]) -> float:
    """Largest joint error to ``targets`` (wrist roll compared modulo a full turn is not needed:
    targets are limit-checked angles and readings are the same joint's)."""
    worst = 0.0
    for name, target in targets.items():
        v = q.get(name)
        if v is None or not math.isfinite(v):
            return math.inf
        worst = max(worst, abs(v - target))
    return worst


def _moved(a: Sequence[float], b: Sequence[float]) -> float:
    return max((abs(x - y) for x, y in zip(a, b)), default=0.0)
