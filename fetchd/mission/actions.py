"""What the mission machine asks the runner to do: effects to start, things to say and record.

Why data and not calls: the machine stays pure (tested with random input
sequences and no robot), and the runner is the one place that touches the
navigator, the manipulator and speech. How each maps onto the daemon:

=================  ===========================================================
``StartApproach``  ``navigator.approach(target, mode, near)``; its ``navigation``
                   result comes back as :class:`~.inputs.NavResult`
``GoTo``           ``navigator.goto(x, y)`` (the home pose; heading advisory)
``StartGrasp``     ``manipulator.grasp(target)``; progress events come back as
                   :class:`~.inputs.ManipProgress`, the end as ``ManipResult``
``PlaceOnFloor``   ``manipulator.place(point=(x, y, z))``, base frame
``PlaceInBin``     ``manipulator.place(target="tag:ID")``
``ArmPose``        ``manipulator.arm_pose(name)`` (``handover``)
``Release``        ``manipulator.release()``
``StopAll``        cancel the navigation and manipulation jobs, stop the base
``Say``            speak (or log) the text
``PhaseChanged``   ``journal.transition`` (and ``journal.finish`` when it
                   carries an outcome), and a ``mission`` event
``Recovery``       ``journal.attempt`` (and a ``mission`` event)
=================  ===========================================================

Every effect action has a ``seq``, new for each effect the machine starts; the
runner tags the inputs that answer it with it (see :mod:`.inputs`). The
machine emits a ``PhaseChanged`` for every transition, so the journal gets
every one without the runner having to diff states.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Union

from .outcome import MissionOutcome


@dataclass(frozen=True)
class StartApproach:
    """Search for ``target`` (Target text: a class, ``person:NAME``, ``tag:ID``) and approach
    it in ``mode``. ``near`` is the last sighting (world x, y), or where the object was dropped:
    a mapped search that starts next to it looks round with the head down first (see
    :meth:`~fetchd.navigation.navigator.Navigator.approach`). ``avoid``: stand spots (world
    x, y) the approach should not end at, where a grasp found the object out of reach."""

    seq: int
    target: str
    mode: str
    near: tuple[float, float] | None = None
    avoid: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class GoTo:
    seq: int
    x: float
    y: float
    theta: float
    why: str = "home"


@dataclass(frozen=True)
class StartGrasp:
    seq: int
    target: str


@dataclass(frozen=True)
class PlaceOnFloor:
    """Lower the held object onto the floor at ``point`` (base frame x, y, z = 0)."""

    seq: int
    point: tuple[float, float, float]


@dataclass(frozen=True)
class PlaceInBin:
    seq: int
    tag_id: int


@dataclass(frozen=True)
class ArmPose:
    seq: int
    name: str


@dataclass(frozen=True)
class Release:
    seq: int
    why: str = ""


@dataclass(frozen=True)
class Withdraw:
    """Forget perception's estimate of ``target`` (Target text): the robot stood where it puts the
    target, looked, and saw nothing there; the next approach searches for it afresh."""

    target: str
    why: str


@dataclass(frozen=True)
class StopAll:
    reason: str


@dataclass(frozen=True)
class Say:
    text: str


@dataclass(frozen=True)
class PhaseChanged:
    """One transition: ``previous`` → ``phase`` at ``at`` (the mission clock), ``elapsed``
    seconds after the job started; ``outcome`` set exactly when ``phase`` is terminal."""

    job: int
    phase: str
    previous: str | None
    at: float
    elapsed: float
    detail: dict[str, Any] = field(default_factory=dict)
    outcome: MissionOutcome | None = None

    def event(self) -> dict[str, Any]:
        """The ``mission`` event's fields."""
        return {"job": self.job, "phase": self.phase, "previous": self.previous,
                "elapsed": round(self.elapsed, 3), "detail": dict(self.detail),
                "outcome": None if self.outcome is None else self.outcome.to_dict()}


@dataclass(frozen=True)
class Recovery:
    """A recovery the machine chose: ``vision_fallback``, ``research``, ``regrasp``,
    ``pause``, ``resume``; ``count`` is how many of that kind this job has used."""

    job: int
    kind: str
    at: float
    count: int
    detail: str = ""


Action = Union[StartApproach, GoTo, StartGrasp, PlaceOnFloor, PlaceInBin, ArmPose, Release, Withdraw, StopAll,
               Say, PhaseChanged, Recovery]
#: actions that move the robot
MOTION = (StartApproach, GoTo, StartGrasp, PlaceOnFloor, PlaceInBin, ArmPose, Release)
#: actions the runner answers with inputs tagged with their seq
EFFECTS = MOTION


def is_motion(action: Action) -> bool:
    return isinstance(action, MOTION)
