"""How a mission ended: the result, a cause a program can branch on, and the reason in words.

Like navigation's and manipulation's outcomes, the reason is for people and
may be reworded; the :class:`MissionCause` is the contract (the benchmark
counts failures by it, ``fetchctl jobs`` groups by it). Every terminal state
has both, so no job ever ends "failed" with nothing to say why. ``detail``
keeps the effect's own cause (``too_wide``, ``unreachable``, ...) where the
mission cause is coarser, and ``phase`` names where it ended (for a timeout,
the phase that ran out of time).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, Mapping


class Result(str, enum.Enum):
    DONE = "done"
    FAILED = "failed"
    CANCELLED = "cancelled"
    INTERRUPTED = "interrupted"     #: the daemon died mid-job (the journal's verdict at start-up)


class MissionCause(str, enum.Enum):
    DELIVERED = "delivered"            #: done: the object is at its destination and released
    CANCELLED = "cancelled"            #: a ``cancel`` request
    TIMEOUT = "timeout"                #: a phase ran past its ``mission.<phase>_timeout``
    REFUSED = "refused"                #: the command was refused (parse, validation) or an effect would not start
    NOT_FOUND = "not_found"            #: the object (or person, or bin) was not found, every mode tried
    UNREACHABLE = "unreachable"        #: known but the base cannot get there
    LOST_TARGET = "lost_target"        #: seen, then lost, and the re-searches ran out
    BLOCKED = "blocked"                #: vision mode stood behind an obstacle
    NOT_HELD = "not_held"              #: every grasp attempt came up empty, every re-search too
    UNGRASPABLE = "ungraspable"        #: this gripper cannot take this object (too wide / narrow / low)
    GRASP_FAILED = "grasp_failed"      #: the grasp job failed otherwise (joint limit, blocked arm, ...)
    STILL_HELD = "still_held"          #: the gripper opened but the object stayed in it
    DROPPED = "dropped"                #: the object fell out of the hand on the way to its destination
    DELIVERY_FAILED = "delivery_failed"  #: the place or hand-over failed otherwise
    ERROR = "error"                    #: an effect reported a bug
    INTERRUPTED = "interrupted"        #: see :attr:`Result.INTERRUPTED`


def parse_enum(kind: type[enum.Enum], value: Any, what: str) -> Any:
    """``kind(value)`` with an error that names what was wrong and what is allowed."""
    try:
        return kind(value)
    except ValueError:
        allowed = ", ".join(m.value for m in kind)
        raise ValueError(f"unknown {what} {value!r}; expected one of {allowed}") from None


@dataclass(frozen=True)
class MissionOutcome:
    """One mission's end. ``phase`` is the mission phase it ended in (a value of
    :class:`~.phases.Phase`, as text so the journal can hold ``interrupted`` ones too)."""

    result: Result
    cause: MissionCause
    reason: str
    phase: str
    detail: str | None = None          #: the effect's own cause value, when there was one

    def __post_init__(self) -> None:
        object.__setattr__(self, "result", parse_enum(Result, self.result, "mission result"))
        object.__setattr__(self, "cause", parse_enum(MissionCause, self.cause, "mission cause"))
        if not isinstance(self.reason, str) or not self.reason.strip():
            raise ValueError("a mission outcome needs a reason in words")
        if (self.result is Result.DONE) != (self.cause is MissionCause.DELIVERED):
            raise ValueError(f"a mission is done exactly when its cause is delivered "
                             f"(result {self.result.value}, cause {self.cause.value})")

    def to_dict(self) -> dict[str, Any]:
        return {"result": self.result.value, "cause": self.cause.value, "reason": self.reason,
                "phase": self.phase, "detail": self.detail}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "MissionOutcome":
        return cls(d["result"], d["cause"], d["reason"], str(d.get("phase", "")), d.get("detail"))
