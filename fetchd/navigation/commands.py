"""What the pure navigation controllers return: a motion command and why.

A ``Navigator`` thread turns ``kind == "drive"`` into
``robot.drive(linear, angular, duration, source="nav")``, ``follow`` into the
path follower's own command, and every other kind into ``robot.stop()`` plus the
action the kind names (plan to ``goal``, replan, report success, report failure). Commands are values, so the controllers stay testable without
a robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: every kind a controller may return
KINDS = ("drive", "follow", "stop", "replan", "plan", "reached", "failed")


@dataclass(frozen=True)
class Command:
    """``kind``: one of ``KINDS``; speeds in m/s and rad/s (zero unless ``drive``); ``reason`` in words."""

    kind: str
    linear: float = 0.0
    angular: float = 0.0
    duration: float = 0.0
    reason: str = ""
    goal: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown command kind {self.kind!r}; expected one of {KINDS}")

    @property
    def moving(self) -> bool:
        return self.kind == "drive" and (self.linear != 0.0 or self.angular != 0.0)


def stop(kind: str = "stop", reason: str = "", goal: tuple[float, float] | None = None) -> Command:
    return Command(kind, 0.0, 0.0, 0.0, reason, goal)


def wrap_angle(a: float) -> float:
    """``a`` in (-π, π]."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi
