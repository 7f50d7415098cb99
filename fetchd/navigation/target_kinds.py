"""How the navigator looks for, and stops before, each kind of target.

Targets are named as the mission names destinations: a COCO class (``"cup"``),
a tag bin (``"tag:ID"``) or a person (``"person:NAME"``). They differ in where
they are seen and how near the robot should come:

* objects and tag bins sit low (the floor, a table, a bin's side), so the head
  looks down while searching and further down once the target is near, and the
  robot stops at ``navigation.standoff``;
* a person is recognised by the face, about 1.6 m up: the head looks *up*
  (a face the camera never sees cannot be recognised), further up when near so
  the face stays in view, and the robot stops at ``navigation.person_standoff``
  — a hand-over distance, not the grasping one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

#: head tilts, rad (negative looks down): searching, and within NEAR_RANGE of the target
LOW_TILT, LOW_NEAR_TILT = -0.35, -0.75
FACE_TILT, FACE_NEAR_TILT = 0.3, 0.6
NEAR_RANGE = 1.2


@dataclass(frozen=True)
class TargetKind:
    """The head tilts and standoff (m) for one target."""

    kind: str            # object | tag | person
    tilt: float
    near_tilt: float
    standoff: float


def kind_of(target: str | None, cfg: Mapping) -> TargetKind:
    """The :class:`TargetKind` of ``target`` (None: a goal with no target, e.g. ``goto``)."""
    name = target or ""
    if name.startswith("person:"):
        return TargetKind("person", FACE_TILT, FACE_NEAR_TILT, float(cfg["person_standoff"]))
    kind = "tag" if name.startswith("tag:") else "object"
    return TargetKind(kind, LOW_TILT, LOW_NEAR_TILT, float(cfg["standoff"]))
