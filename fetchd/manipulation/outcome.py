"""How a manipulation job ended: the result, and for a failure a cause a program can branch on.

Why a closed set of causes beside the reason in words: the mission decides
what to do next from the cause — ``not_found`` means search again,
``out_of_reach`` after the allowed base moves means approach again,
``too_wide`` / ``too_narrow`` / ``too_low`` / ``too_high`` mean this gripper (or arm) cannot take the
object (tell the user), ``not_held`` after every attempt means give up on this
object, ``estop`` / ``cancelled`` / ``rejected`` mean someone or something
stopped the robot. The planner's and the IK's own causes
(:class:`~.plan.RejectCause`, :class:`~.ik.Cause`) map onto these by value.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

from ..errors import FetchdError


class Result(str, enum.Enum):
    HELD = "held"              #: a grasp (or pick) ended with the object verified in the hand
    PLACED = "placed"          #: a place or release opened the gripper and the object left it
    REACHED = "reached"        #: an arm_pose move arrived
    NOT_HELD = "not_held"      #: every grasp attempt was verified empty
    FAILED = "failed"          #: anything else; see the cause


class Cause(str, enum.Enum):
    NOT_FOUND = "not_found"            #: the target was not seen (in the image, or by the search)
    NO_POINTS = "no_points"            #: the depth in the box was too thin to plan on
    TOO_LOW = "too_low"
    TOO_WIDE = "too_wide"
    TOO_NARROW = "too_narrow"
    OUT_OF_REACH = "out_of_reach"      #: still out of reach after the allowed base moves
    TOO_HIGH = "too_high"              #: above the arm's top-down reach (with a pre-grasp) wherever the base stands
    JOINT_LIMIT = "joint_limit"        #: in reach, but no wrist roll or pitch within the limits
    NOT_HELD = "not_held"              #: every attempt was verified empty
    UNCERTAIN = "uncertain"            #: the verification could not tell (never reported as held)
    BLOCKED = "blocked"                #: the arm stopped short of a waypoint (a collision, a weak motor)
    TIMEOUT = "timeout"                #: a move, or the whole job, ran past its time
    NAVIGATION = "navigation"          #: pick's search or approach failed (its own cause is in ``navigation``)
    NOT_HOLDING = "not_holding"        #: a place with nothing in the hand
    STILL_HELD = "still_held"          #: the gripper opened but the object stayed between the fingers
    REJECTED = "rejected"              #: the control layer refused a command (e-stop, fault, shutdown)
    ESTOP = "estop"
    CANCELLED = "cancelled"
    REPLACED = "replaced"              #: a new request replaced the job
    ERROR = "error"                    #: a bug or a driver exception; the reason says which


@dataclass(frozen=True)
class Attempt:
    """One grasp attempt: the plan it ran (as a dict), its verdict and why."""

    number: int
    yaw: float | None
    result: str
    reason: str
    plan: dict | None = None
    verdict: dict | None = None

    def to_dict(self) -> dict:
        return {"attempt": self.number, "yaw": self.yaw, "result": self.result, "reason": self.reason,
                "plan": self.plan, "verdict": self.verdict}


@dataclass(frozen=True)
class ManipOutcome:
    job: str
    target: str | None
    result: Result
    cause: Cause | None
    reason: str
    attempts: tuple[Attempt, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"job": self.job, "target": self.target, "result": self.result.value,
                "cause": None if self.cause is None else self.cause.value, "reason": self.reason,
                "attempts": [a.to_dict() for a in self.attempts], **self.extra}


def cause_of(value: str) -> Cause:
    """The manipulation cause for a planner or IK cause value (they share the names)."""
    try:
        return Cause(value)
    except ValueError:
        return Cause.ERROR


class ObjectLost(FetchdError):
    """A place or hand-over of an object the gripper no longer holds: it fell out on the way. Kept
    here, with the outcomes, so the mission can tell it from other refusals without importing the
    manipulator."""
