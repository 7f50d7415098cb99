"""What the mission machine is told: the command, the effects' results, the person's requests, time.

Why typed inputs and not raw events: the machine decides on the effects'
*causes* (navigation's :class:`~fetchd.navigation.outcome.Cause`,
manipulation's :class:`~fetchd.manipulation.outcome.Result` and ``Cause``),
so each input checks its values when it is built and a runner that feeds a
misspelt cause fails at once, where it fed it, not three phases later.

The runner's contract (it owns the effects, the machine owns the decisions):

* Every motion action carries a ``seq`` (:mod:`.actions`); the runner tags
  what comes back from executing it — the navigation or manipulation result,
  a grasp job's progress, a fallback notice, or :class:`EffectRefused` when
  the request raised — with that same ``seq``. The machine ignores an input
  whose ``seq`` is not that of the effect it is waiting for, so a late result
  of a job it replaced, or of one an e-stop cancelled, cannot move it.
* On an e-stop it feeds :class:`EStop` (before, or after, the results the
  e-stop's stop hooks produce: a result cancelled by someone else pauses the
  mission too); after ``reset_estop``, :class:`EStopReset`; on the user's
  ``resume``, :class:`Resume`.
* It feeds :class:`Tick` at least once a second while a job runs: the
  per-phase timeouts and the hand-over timeout are checked on ticks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Union

from ..drivers.types import Pose2D
from ..manipulation.outcome import Cause as ManipCause
from ..manipulation.outcome import Result as ManipResultKind
from ..navigation.outcome import Cause as NavCause
from ..navigation.outcome import parse_cause
from ..targets import Target, TargetError
from .outcome import parse_enum

DESTINATION_KINDS = ("home", "person", "tag")
NAV_MODES = ("mapped", "vision")


# -- the command ------------------------------------------------------------------------
@dataclass(frozen=True)
class Destination:
    """Where the object goes: ``home`` (the pose at command time), a ``person`` by name, or a
    ``tag`` bin by id (a bin's spoken name is resolved to its id before the mission starts)."""

    kind: str
    name: str = ""
    tag_id: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in DESTINATION_KINDS:
            raise ValueError(f"destination kind {self.kind!r}: must be one of {', '.join(DESTINATION_KINDS)}")
        if self.kind == "person" and not (isinstance(self.name, str) and self.name.strip()):
            raise ValueError("a person destination needs the person's name")
        if self.kind == "tag" and (not isinstance(self.tag_id, int) or isinstance(self.tag_id, bool)
                                   or self.tag_id < 0):
            raise ValueError(f"a tag destination needs its tag id (a whole number >= 0), got {self.tag_id!r}; "
                             "resolve a bin's name against perception.tag_destinations first")

    @property
    def target(self) -> Target | None:
        """The navigation target of the destination (None for home, reached by a goto)."""
        if self.kind == "person":
            return Target.person(self.name)
        if self.kind == "tag":
            return Target.tag(self.tag_id)
        return None

    def to_dict(self) -> dict[str, Any]:
        if self.kind == "tag":
            out: dict[str, Any] = {"kind": "tag", "id": self.tag_id}
            if self.name:
                out["name"] = self.name
            return out
        return {"kind": self.kind, "name": self.name} if self.kind == "person" else {"kind": "home"}


@dataclass(frozen=True)
class MissionCommand:
    """The part of a parsed command the mission runs on: ``{action, object, destination}``
    (the parser's JSON schema). ``object`` is a detector class (already validated)."""

    object: str
    destination: Destination
    action: str = "bring"

    def __post_init__(self) -> None:
        try:
            target = Target.parse(self.object)
        except TargetError as exc:
            raise ValueError(f"command object: {exc}") from None
        if target.kind.value != "object":
            raise ValueError(f"command object {self.object!r}: must be an object class, not a {target.kind.value}")

    @property
    def target(self) -> Target:
        return Target.object_class(self.object)

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any] | Any) -> "MissionCommand":
        """From the parser's JSON shape, or from an object with ``to_dict()`` giving it."""
        if not isinstance(m, Mapping) and hasattr(m, "to_dict"):
            m = m.to_dict()
        if not isinstance(m, Mapping):
            raise ValueError(f"a command is a mapping {{action, object, destination}}, got {type(m).__name__}")
        dest = m.get("destination")
        if not isinstance(dest, Mapping) or "kind" not in dest:
            raise ValueError(f"command destination {dest!r}: must be a mapping with kind home, person or tag")
        kind = dest["kind"]
        name = dest.get("name") or ""
        tag_id = dest.get("id") if kind == "tag" else None
        obj = m.get("object")
        if not isinstance(obj, str):
            raise ValueError(f"command object {obj!r}: must be an object class name")
        return cls(obj, Destination(kind, name if isinstance(name, str) else str(name), tag_id),
                   str(m.get("action") or "bring"))

    def to_dict(self) -> dict[str, Any]:
        return {"action": self.action, "object": self.object, "destination": self.destination.to_dict()}

    def describe(self) -> str:
        """In words, for replies: 'the banana to Alice', 'the cup to the banana bin'."""
        d = self.destination
        where = {"home": "back here", "person": f"to {d.name}",
                 "tag": f"to the {d.name}" if d.name else f"to tag {d.tag_id}"}[d.kind]
        return f"the {self.object} {where}"


def _point(p: Any, what: str) -> tuple[float, float] | None:
    if p is None:
        return None
    try:
        x, y = (float(v) for v in p)
    except (TypeError, ValueError):
        raise ValueError(f"{what} {p!r}: must be (x, y) in metres or None") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{what} {p!r}: coordinates must be finite")
    return (x, y)


def _seq(seq: Any) -> None:
    if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0:
        raise ValueError(f"seq {seq!r}: must be the whole number of the action this answers")


# -- inputs -----------------------------------------------------------------------------
@dataclass(frozen=True)
class CommandAccepted:
    """LISTEN's end: a validated command, the robot's pose when it was given (the home a
    ``home`` delivery returns to) and the navigation mode to start in (``navigation.mode``)."""

    command: MissionCommand
    home: Pose2D
    nav_mode: str = "mapped"

    def __post_init__(self) -> None:
        if self.nav_mode not in NAV_MODES:
            raise ValueError(f"nav_mode {self.nav_mode!r}: must be 'mapped' or 'vision'")
        if not all(math.isfinite(v) for v in (self.home.x, self.home.y, self.home.theta)):
            raise ValueError(f"home pose {self.home}: must be finite")


@dataclass(frozen=True)
class CommandRefused:
    """LISTEN's other end: no command (empty transcript, unknown object, low confidence...)."""

    reason: str


@dataclass(frozen=True)
class NavResult:
    """A navigation job ended (its ``navigation`` result event). ``estimate`` is where the
    target was last localised, world frame (perception's best estimate), if it was."""

    seq: int
    reached: bool
    cause: NavCause | None = None
    reason: str = ""
    estimate: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        _seq(self.seq)
        if self.cause is not None:
            object.__setattr__(self, "cause", parse_cause(self.cause))
        if self.reached != (self.cause is None):
            raise ValueError(f"a navigation result has a cause exactly when it failed "
                             f"(reached={self.reached}, cause={self.cause})")
        object.__setattr__(self, "estimate", _point(self.estimate, "estimate"))

    @classmethod
    def from_event(cls, seq: int, ev: Mapping[str, Any], estimate=None) -> "NavResult":
        """From a ``navigation`` result event (``result`` reached/failed, ``cause``, ``reason``)."""
        if ev.get("result") not in ("reached", "failed"):
            raise ValueError(f"not a navigation result: result is {ev.get('result')!r}")
        reached = ev["result"] == "reached"
        return cls(seq, reached, None if reached else ev.get("cause"), str(ev.get("reason", "")), estimate)


@dataclass(frozen=True)
class NavFallback:
    """The navigator itself went on in vision mode (``navigation.vision_fallback``)."""

    seq: int
    reason: str = ""

    def __post_init__(self) -> None:
        _seq(self.seq)


@dataclass(frozen=True)
class ManipProgress:
    """A grasp job entered one of its phases (``manipulation`` event with ``state: progress``)."""

    seq: int
    phase: str
    attempt: int = 1

    def __post_init__(self) -> None:
        _seq(self.seq)
        if not isinstance(self.phase, str) or not self.phase:
            raise ValueError(f"manipulation phase {self.phase!r}: must be a phase name")
        if not isinstance(self.attempt, int) or self.attempt < 1:
            raise ValueError(f"attempt {self.attempt!r}: must be a whole number >= 1")


@dataclass(frozen=True)
class ManipResult:
    """A manipulation job ended: ``held``, ``placed``, ``reached``, ``not_held`` or ``failed``
    with a cause (:mod:`fetchd.manipulation.outcome`); ``where``: the robot's position then
    (world x, y), if the runner knew it."""

    seq: int
    result: ManipResultKind
    cause: ManipCause | None = None
    reason: str = ""
    where: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        _seq(self.seq)
        object.__setattr__(self, "result", parse_enum(ManipResultKind, self.result, "manipulation result"))
        if self.cause is not None:
            object.__setattr__(self, "cause", parse_enum(ManipCause, self.cause, "manipulation cause"))
        ok = self.result in (ManipResultKind.HELD, ManipResultKind.PLACED, ManipResultKind.REACHED)
        if ok and self.cause is not None:
            raise ValueError(f"a {self.result.value} result has no cause (got {self.cause.value})")
        if not ok and self.cause is None:
            raise ValueError(f"a {self.result.value} result needs a cause")

    @classmethod
    def from_event(cls, seq: int, ev: Mapping[str, Any], where: tuple[float, float] | None = None) -> "ManipResult":
        return cls(seq, ev.get("result"), ev.get("cause"), str(ev.get("reason", "")), where)


@dataclass(frozen=True)
class EffectRefused:
    """The runner could not start the action ``seq`` (its request raised: busy, bad point...);
    ``lost``: because the object it was to deliver is no longer in the hand, and ``where`` the
    robot's position then (world x, y), near which it fell."""

    seq: int
    reason: str
    lost: bool = False
    where: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        _seq(self.seq)
        object.__setattr__(self, "where", _point(self.where, "drop position"))


@dataclass(frozen=True)
class ObjectLost:
    """The carried object is no longer in the hand (the fingers' gap says nothing is between
    them), noticed on the way to the destination; ``reason`` says how it was told, ``where`` is
    the robot's position then (world x, y): the object lies near it."""

    reason: str
    where: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "where", _point(self.where, "drop position"))


@dataclass(frozen=True)
class FaceRecognised:
    """Perception recognised ``name``'s face (at ``position``, world frame, if localised)."""

    name: str
    position: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _point(self.position, "face position"))


@dataclass(frozen=True)
class ReleaseRequest:
    """The person said or sent ``release``."""


@dataclass(frozen=True)
class Pull:
    """The arm's effort says someone pulls the held-out object."""


@dataclass(frozen=True)
class EStop:
    """The e-stop latched (everything already stopped; the mission pauses)."""

    reason: str = "e-stop"


@dataclass(frozen=True)
class EStopReset:
    """``reset_estop`` cleared the latch; the mission stays paused until :class:`Resume`."""


@dataclass(frozen=True)
class Resume:
    """The user's ``resume``: go on from the current phase (refused while the e-stop is latched)."""


@dataclass(frozen=True)
class Cancel:
    """The user's ``cancel``."""

    reason: str = ""


@dataclass(frozen=True)
class Tick:
    """Time passed (the ``now`` given to :func:`~.machine.step`); checks the timeouts."""


Input = Union[CommandAccepted, CommandRefused, NavResult, NavFallback, ManipProgress, ManipResult,
              EffectRefused, ObjectLost, FaceRecognised, ReleaseRequest, Pull, EStop, EStopReset, Resume, Cancel, Tick]
#: inputs that answer an action (they carry its ``seq``)
EFFECT_INPUTS = (NavResult, NavFallback, ManipProgress, ManipResult, EffectRefused)
