"""One manipulation job's state: what was asked, which phase it is in, and what it has learnt.

The manipulator holds at most one job; the phase logic (:mod:`.grasping`,
:mod:`.placing`) keeps its progress here, so a new request replaces all of it
at once, and ``status`` reports it without reaching into the phase code.

Jobs and their phases:

* ``grasp`` — ``look`` (centre the target in the image by tilting the head)
  → ``plan`` (PLAN_GRASP on a fresh detection) → ``pre_grasp`` (open, go
  ``pregrasp_height`` above) → ``descend`` (straight line) → ``close`` →
  ``lift`` → ``carry`` → ``verify_place`` (the old place in the depth image)
  → ``verify_fingers`` (the head looks at the gripper) → ``tuck`` (down to
  the standard carry pose, when the object came from a table) → held; on a
  verdict other than held: ``reopen`` → ``retreat`` → ``look`` again, up to
  ``max_attempts``; an out-of-reach plan goes through ``reposition`` (turn
  and creep the base) first;
* ``pick`` — ``approach`` (navigation's search and approach) then ``grasp``'s;
* ``place`` — (``place_look``: the head on a bin's stale sighting until its
  tag is seen again, turning the base to see the tag past the carried arm,
  :mod:`.bin_look`, then ``place_face_bin`` to face the bin again)
  → ``place_above`` → ``place_lower`` → ``place_open`` →
  ``place_retreat`` → placed (fingers that opened short are judged after the
  retreat); ``release`` — ``place_open`` where the arm is (opened once more
  if the fingers stopped short);
* ``arm_pose`` — ``pose``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..drivers.types import RGBDFrame
from ..targets import Target
from .motion import ArmMove
from .outcome import Attempt


@dataclass
class ManipJob:
    kind: str                                   # grasp | pick | place | release | arm_pose
    id: int = 0                                 # the manipulator's job counter: tells a job from its replacement
    target: Target | None = None
    phase: str = "look"
    started: float = 0.0
    phase_started: float = 0.0
    move: ArmMove | None = None
    # -- look
    tilt: float | None = None                   # the head tilt last commanded
    pan: float = 0.0                            # and its pan (a tilt only while the object fits the view)
    head_moved: float = -1.0                    # when; frames captured before it settles are skipped
    sweep_index: int = 0
    centring_steps: int = 0
    # -- plan and grasp
    attempts: list[Attempt] = field(default_factory=list)
    tried_yaws: list[float] = field(default_factory=list)
    repositions: int = 0
    plan: Any = None                            # the GraspPlan being executed
    chosen: Any = None                          # its candidate this attempt runs (best, or an alternative)
    plan_frame: RGBDFrame | None = None         # the frame it was planned on (depth before, for verify)
    plan_box: tuple[float, float, float, float] | None = None
    plan_tilt: float | None = None
    line: tuple = ()                            # the descent's IK waypoints
    close_target: float | None = None
    opened_to: float | None = None
    reposition_goal: tuple[float, float, float] | None = None   # x, y, theta in odometry
    reposition_turned: bool = False
    blocked_ahead: bool = False          # a forward base move stopped at the closing gap (a table edge)
    unfold: tuple = ()                   # the waypoints out to the pre-grasp (retreats go back along them)
    ending: tuple | None = None          # (result, cause, reason) to finish with once the arm is stowed
    # -- verify
    signals: list = field(default_factory=list)
    finger_looks: int = 0
    verdict: Any = None
    # -- pick
    nav_before: Any = None                      # navigator.last_result when pick's approach began
    # -- place
    place_point: tuple[float, float, float] | None = None       # grasp point above the surface, base frame
    place_target: str | None = None             # the bin's tag (``tag:N``) a place looks for again first
    look_origin: Any = None                     # map pose where a look that turns the base began (Pose2D)
    look_since: float = 0.0                     # when the base began to turn for the look
    look_heading: float = 0.0                   # the heading a look beside the arm turns to (rad)
    look_turned: float | None = None            # when that turn was done
    opens: int = 0                              # gripper opens of this place or release
    released: bool = False                      # the open reached the open width (else judged after the retreat)
    open_short: float | None = None             # where the fingers stopped when they opened short, m
    pose_name: str | None = None
    history: list[str] = field(default_factory=list)
    picture: str | None = None                  # this job's latest grasp picture

    @property
    def attempt(self) -> int:
        """The attempt under way, from 1."""
        return len(self.attempts) + 1

    def to_dict(self) -> dict:
        return {"id": self.id, "job": self.kind, "target": None if self.target is None else str(self.target),
                "phase": self.phase, "attempt": self.attempt, "repositions": self.repositions,
                "plan": None if self.plan is None else self.plan.to_dict(),
                "move": None if self.move is None else self.move.to_dict(),
                "attempts": [a.to_dict() for a in self.attempts],
                "pose": self.pose_name}
