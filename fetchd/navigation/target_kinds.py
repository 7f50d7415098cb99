"""How the navigator looks for, and stops before, each kind of target.

Targets (:class:`fetchd.targets.Target`) are objects of a COCO class, tag bins
and people. They differ in where they are seen and how near the robot should
come:

* objects and tag bins sit low (the floor, a table, a bin's side), so the head
  looks down while searching and further down once the target is near, and the
  robot stops at ``navigation.standoff``;
* a person is recognised by the face, about 1.6 m up, which a camera looking
  down at the floor never sees; but a camera looking up no longer sees the low
  obstacles ahead, and a robot driving blind into a chair spins its wheels and
  ruins its odometry (seen in the simulator). So in mapped mode the head looks
  up only while the robot turns in place (the 360° scans, where faces are
  found) and down whenever it drives; the approach then closes in on the
  person's map estimate rather than on a face in view. Vision mode steers by
  the face, so there it looks up throughout (further when near) and relies on
  the reactive check seeing the person's body. The robot stops at
  ``navigation.person_standoff``, a hand-over distance, not the grasping one.

A tag is read only from near (0.17 m is about 18 px across at 2.7 m on a 320-px camera), so a
search for a bin counts floor as searched once the camera has seen it from within
``navigation.tag_search_range``, not from across the room (``search_range``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..targets import Kind, Target
from .params import section

#: head tilts, rad (negative looks down): searching, and within NEAR_RANGE of the target
LOW_TILT, LOW_NEAR_TILT = -0.35, -0.75
FACE_TILT, FACE_NEAR_TILT = 0.45, 0.7
NEAR_RANGE = 1.2


@dataclass(frozen=True)
class TargetKind:
    """The head tilts (rad) and standoff (m) for one target.

    ``scan_tilt`` while turning in place to look around, ``drive_tilt`` while
    driving in mapped mode, ``tilt`` while vision mode searches (its approach
    then tracks the target's row, :mod:`.vision_tilt`). ``near_tilt`` is the
    fixed tilt within NEAR_RANGE that tracking replaced, the peer its tests
    compare against.
    """

    kind: str            # object | tag | person
    scan_tilt: float
    drive_tilt: float
    tilt: float
    near_tilt: float
    standoff: float
    #: floor counts as searched once seen from within this (m); None: once seen at all
    search_range: float | None = None

    @property
    def seen_while_driving(self) -> bool:
        """Whether mapped mode keeps the target in view as it drives (else it uses the estimate)."""
        return self.drive_tilt == self.scan_tilt


def kind_of(target: Target | str | None, cfg: Any) -> TargetKind:
    """The :class:`TargetKind` of ``target`` (None: a goal with no target, e.g. ``goto``);
    ``cfg`` is anything :func:`.params.section` takes."""
    cfg = section(cfg)
    kind = Kind.OBJECT if target is None else Target.parse(target).kind
    if kind is Kind.PERSON:
        return TargetKind(kind.value, FACE_TILT, LOW_TILT, FACE_TILT, FACE_NEAR_TILT, cfg.person_standoff)
    search_range = cfg.tag_search_range if kind is Kind.TAG else None
    return TargetKind(kind.value, LOW_TILT, LOW_TILT, LOW_TILT, LOW_NEAR_TILT, cfg.standoff, search_range)
