"""Shared helpers for the mission machine's tests: a driver that feeds inputs and keeps the actions."""

from __future__ import annotations

from fetchd.drivers.types import Pose2D
from fetchd.mission import actions as A
from fetchd.mission import inputs as I
from fetchd.mission import machine as M

HOME = Pose2D(1.0, -2.0, 0.5)


def command(obj: str = "banana", kind: str = "tag", name: str = "", tag_id: int | None = 2) -> I.MissionCommand:
    dest = {"kind": kind}
    if name:
        dest["name"] = name
    if kind == "tag":
        dest["id"] = tag_id
    return I.MissionCommand.from_mapping({"action": "bring", "object": obj, "destination": dest})


class Run:
    """One mission: ``feed`` inputs at increasing times; ``actions`` holds every action emitted."""

    def __init__(self, config: dict | None = None, job: int = 7, now: float = 100.0) -> None:
        self.now = now
        self.state, first = M.start(job, config or {}, now)
        self.actions: list = list(first)
        self.last: list = []

    def feed(self, inp, dt: float = 1.0) -> list:
        self.now += dt
        self.state, self.last = M.step(self.state, inp, self.now)
        self.actions += self.last
        return self.last

    def accept(self, cmd: I.MissionCommand | None = None, mode: str = "mapped") -> list:
        return self.feed(I.CommandAccepted(cmd or command(), HOME, mode))

    @property
    def seq(self) -> int:
        return self.state.seq

    def phases(self) -> list[str]:
        return [a.phase for a in self.actions if isinstance(a, A.PhaseChanged)]

    def of(self, kind, actions=None) -> list:
        return [a for a in (self.last if actions is None else actions) if isinstance(a, kind)]

    def one(self, kind):
        found = self.of(kind)
        assert len(found) == 1, f"expected one {kind.__name__} in {self.last}"
        return found[0]

    def grasp_to_held(self) -> None:
        """From SEARCH: the approach reaches, the grasp runs its phases and holds."""
        self.feed(I.NavResult(self.seq, True, None, "reached", estimate=(3.0, 1.0)))
        for phase in ("look", "plan", "pre_grasp", "descend", "close", "lift", "carry", "verify_place",
                      "verify_fingers"):
            self.feed(I.ManipProgress(self.seq, phase, 1))
        self.feed(I.ManipResult(self.seq, "held", None, "verified"))
