"""The mission's phases, and how the manipulator's own progress phases map onto them.

Why a closed enum: the phase is what the journal records, what ``mission``
events carry and what a per-phase timeout is named after, so a typo'd phase
must be impossible rather than a new row in a report. The terminal phases
(``DONE``, ``FAILED``, ``CANCELLED``) are absorbing: the machine ignores every
input once it has reached one.

One manipulator ``grasp`` job runs PLAN_GRASP, PRE_GRASP, GRASP and
VERIFY_GRASP on its own and reports each of its finer phases as a progress
event; :data:`MANIP_PHASES` says which mission phase each one belongs to, so
the mission follows the job instead of driving it step by step. The
manipulator's re-grasp loop (``put_back`` → ``reopen`` → ``retreat`` →
``look``) maps back to PLAN_GRASP once it looks again.
"""

from __future__ import annotations

import enum


class Phase(str, enum.Enum):
    """Where a fetch mission is; the string values appear in events, status and the journal."""

    LISTEN = "LISTEN"              #: waiting for the command (recording, transcribing, parsing)
    SEARCH = "SEARCH"              #: navigation searches for the object and approaches it
    PLAN_GRASP = "PLAN_GRASP"      #: the grasp job centres the object and plans on its depth
    PRE_GRASP = "PRE_GRASP"        #: the arm opens and goes above the grasp point
    GRASP = "GRASP"                #: straight descent, close, lift
    VERIFY_GRASP = "VERIFY_GRASP"  #: carry pose, then the several-signal held check
    RETURN = "RETURN"              #: to the destination: home pose, the person, the tag bin
    DELIVER = "DELIVER"            #: floor place, hand-over or bin drop, and the release
    DONE = "DONE"
    FAILED = "FAILED"
    CANCELLED = "CANCELLED"

    @property
    def terminal(self) -> bool:
        return self in TERMINAL

    @property
    def config_key(self) -> str:
        """The ``[mission]`` key holding this phase's timeout (terminal phases have none)."""
        return f"{self.value.lower()}_timeout"


TERMINAL = frozenset({Phase.DONE, Phase.FAILED, Phase.CANCELLED})
#: the phases a timeout applies to, in mission order
TIMED = tuple(p for p in Phase if p not in TERMINAL)
#: the phases a grasp job drives through its progress events
GRASPING = frozenset({Phase.PLAN_GRASP, Phase.PRE_GRASP, Phase.GRASP, Phase.VERIFY_GRASP})

#: manipulator progress phase (:mod:`fetchd.manipulation.job`) -> mission phase; None: no change
#: (a re-grasp's way back, which ends in ``look`` again, and phases of jobs other than grasp)
MANIP_PHASES: dict[str, Phase | None] = {
    "look": Phase.PLAN_GRASP,
    "settle": Phase.PLAN_GRASP,
    "reposition": Phase.PLAN_GRASP,
    "plan": Phase.PLAN_GRASP,
    "pre_grasp": Phase.PRE_GRASP,
    "descend": Phase.GRASP,
    "close": Phase.GRASP,
    "lift": Phase.GRASP,
    "carry": Phase.VERIFY_GRASP,
    "verify_place": Phase.VERIFY_GRASP,
    "verify_fingers": Phase.VERIFY_GRASP,
    "tuck": Phase.VERIFY_GRASP,
    "put_back": None,
    "reopen": None,
    "retreat": None,
}


def mission_phase_of(manip_phase: str) -> Phase | None:
    """The mission phase a grasp job's progress phase belongs to (None: stay where it is,
    also for a phase this table does not know yet, so a new manipulator phase cannot
    derail a running mission)."""
    return MANIP_PHASES.get(manip_phase)


class Stage(str, enum.Enum):
    """Steps inside DELIVER (``NONE`` in every other phase).

    ``PLACING`` — a place on the floor or into a tag bin is running (it opens the gripper
    and verifies the release itself); ``POSING`` — the arm goes to the hand-over pose;
    ``AWAITING`` — held out, waiting for ``release``, a pull or the hand-over timeout;
    ``RELEASING`` — the gripper opens and the release is verified.
    """

    NONE = "none"
    PLACING = "placing"
    POSING = "posing"
    AWAITING = "awaiting"
    RELEASING = "releasing"
