"""One navigation job's state: what was asked, and where its controllers have got to.

The navigator holds at most one job; its behaviours (:mod:`.mapped`) keep
their progress here, so a new request replaces all of it at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..targets import Target
from .target_kinds import LOW_TILT


@dataclass
class Job:
    kind: str                                  # explore | goto | approach | home
    mode: str                                  # mapped | vision
    goal: tuple[float, float] | None = None
    target: Target | None = None               # what an approach looks for
    avoid: tuple[tuple[float, float], ...] = ()  # stand spots an approach should not end at
    phase: str = "scan"
    paused: bool = False
    started: float = 0.0
    scanned: float = 0.0
    last_theta: float | None = None
    cycles: int = 0
    recover_until: float = -1.0
    tilt: float = LOW_TILT
    reactive_stops: int = 0
    approach_stops: int = 0                    # an approach's reactive stops since it last got nearer
    stops_best: float | None = None            # its distance to the target when that count began
    stops_since: float = 0.0                   # and when
    backouts: int = 0                          # times a goto/home backed out of the inflated margin
    restarts: int = 0
    creep_best: float | None = None
    creep_since: float = 0.0
    goal_frontier: tuple[float, float] | None = None
    goal_is_fallback: bool = False             # a closer look, blacklisted once reached
    history: list[str] = field(default_factory=list)
    fallback_from: dict | None = None          # the mapped outcome this vision job continues
    route: str = "map"                         # how a goto/home travels: map | crossing | trail

    def to_dict(self) -> dict:
        return {"job": self.kind, "mode": self.mode, "goal": self.goal,
                "target": None if self.target is None else str(self.target),
                "phase": self.phase, "paused": self.paused, "route": self.route}
