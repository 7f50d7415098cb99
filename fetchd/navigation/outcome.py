"""How a navigation job ended: reached, or failed with a cause a program can branch on.

The reason in words is for people and logs and may be reworded at any time;
the :class:`Cause` is the contract. The mission (fall back to vision, search
again, ask the user, give up) and the mapped-to-vision fallback
(:mod:`.fallback`) decide on the cause alone, never on the wording.

Every ``navigation`` result event and ``status()["navigation"]["last_result"]``
carry both: ``result`` (``reached`` / ``failed``), ``cause`` (a :class:`Cause`
value, or null when reached) and ``reason``. :meth:`NavOutcome.from_event`
reads one back.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, Mapping


class Cause(str, enum.Enum):
    """Why a job failed. Where each is set:

    ``not_found``
        the search ended without the target: mapped mode explored every
        reachable frontier (``mapped._next_frontier``); vision mode turned a full
        circle from each spot it could roam to (``vision._scan``).
    ``unreachable``
        the goal is known but the base cannot get there: no path to a ``goto`` /
        ``home`` goal (``mapped._travel``), the final creep towards the target
        stopped gaining ground (``mapped._creep``), or an approach's reactive stops
        kept coming without it getting nearer (``mapped._approach_stopped``).
    ``lost_target``
        the approach saw the target, then lost sight of it for
        ``target_lost_timeout`` with no estimate left to restart from
        (``approach.Approach``).
    ``blocked``
        vision mode stood behind an obstacle for ``vision_blocked_timeout``; it
        has no map to go round (``vision._drive``).
    ``rejected``
        the robot refused a motion command (e-stop latched, a device fault):
        retrying will not help until that is cleared (``navigator._apply``).
    ``cancelled``
        a ``cancel`` request, ``explore cancel``, or a stop / e-stop, whose stop
        hook cancels the job (``navigator.cancel``).
    ``replaced``
        a new request took over the navigator (``navigator._begin``).
    ``timeout``
        the caller's time budget ran out and it cancelled with this cause
        (``navigator.cancel(cause=Cause.TIMEOUT)``; the sim episode runner does).
    ``error``
        a navigation cycle raised: a bug, logged with its traceback
        (``navigator._safe_cycle``).
    """

    NOT_FOUND = "not_found"
    UNREACHABLE = "unreachable"
    LOST_TARGET = "lost_target"
    BLOCKED = "blocked"
    REJECTED = "rejected"
    CANCELLED = "cancelled"
    REPLACED = "replaced"
    TIMEOUT = "timeout"
    ERROR = "error"


def parse_cause(value: Any) -> Cause:
    """``Cause(value)``, with an error that lists the causes there are."""
    try:
        return Cause(value)
    except ValueError:
        allowed = ", ".join(c.value for c in Cause)
        raise ValueError(f"unknown navigation cause {value!r}; expected one of {allowed}") from None


@dataclass(frozen=True)
class NavOutcome:
    """One job's end. ``reached`` ⇔ ``cause is None``; ``job`` and ``mode`` say what ran."""

    reached: bool
    cause: Cause | None
    reason: str
    job: str = ""        # explore | goto | approach | home
    mode: str = ""       # mapped | vision

    def __post_init__(self) -> None:
        if self.cause is not None:
            object.__setattr__(self, "cause", parse_cause(self.cause))
        if self.reached != (self.cause is None):
            raise ValueError(f"a navigation outcome has a cause exactly when it failed "
                             f"(reached={self.reached}, cause={self.cause})")

    @classmethod
    def success(cls, reason: str, job: str = "", mode: str = "") -> "NavOutcome":
        return cls(True, None, reason, job, mode)

    @classmethod
    def failure(cls, cause: Cause, reason: str, job: str = "", mode: str = "") -> "NavOutcome":
        return cls(False, cause, reason, job, mode)

    @property
    def result(self) -> str:
        return "reached" if self.reached else "failed"

    def to_dict(self) -> dict[str, Any]:
        """The event fields: ``job``, ``mode``, ``result``, ``cause`` (value or None), ``reason``."""
        return {"job": self.job, "mode": self.mode, "result": self.result,
                "cause": None if self.cause is None else self.cause.value, "reason": self.reason}

    @classmethod
    def from_event(cls, ev: Mapping[str, Any]) -> "NavOutcome":
        """The outcome a ``navigation`` result event (or ``last_result``) reports."""
        if ev.get("result") not in ("reached", "failed"):
            raise ValueError(f"not a navigation result: result is {ev.get('result')!r}, "
                             "expected 'reached' or 'failed'")
        reached = ev["result"] == "reached"
        cause = None if reached else parse_cause(ev.get("cause"))
        return cls(reached, cause, str(ev.get("reason", "")), str(ev.get("job", "")), str(ev.get("mode", "")))
