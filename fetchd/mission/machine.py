"""The fetch mission as a pure transition function: ``step(state, input, now) -> (state, actions)``.

Why pure: every decision the mission makes — when to fall back to vision
mode, when to search again, when a phase has run out of time, what an e-stop
or a cancel does to an object in the hand — is then a function of what it was
told, testable with random input sequences and no robot (PX4's failsafe
tests work the same way). The effects live in the runner: it executes the
:mod:`.actions` and feeds back :mod:`.inputs`; the clock is the ``now`` it
passes.

The rules, in the issue's words:

* LISTEN → SEARCH on an accepted command (the home pose recorded with it);
  SEARCH approaches the object; one grasp job then runs PLAN_GRASP …
  VERIFY_GRASP (the machine follows its progress); RETURN goes home, or
  searches for and approaches the person or the tag bin; DELIVER places on the
  floor, drops into the bin, or holds the object out until ``release``, a pull
  or ``handover_release_timeout``; a verified release is DONE.
* A mapped approach that fails ``not_found``, ``unreachable`` or
  ``lost_target`` is tried again in vision mode (``mission.vision_fallback``)
  for the rest of that leg; the trip to the destination starts in the
  command's mode again (a bin or person seen while searching is on the map)
  and falls back on its own failure; a target lost during an approach is
  searched for again from its last sighting; a grasp that ends ``not_held`` (after the manipulator's own
  re-grasps) or cannot find or reach the object goes back to SEARCH from the
  last sighting. A drop into a bin that cannot start or fails for want of the
  bin (its tag not seen again from where the robot stands, the bin out of
  reach) goes back to RETURN to approach the bin again.
  Re-searches and re-approaches are bounded by ``mission.max_researches``.
* An e-stop pauses: effects are void, nothing moves, and only ``resume`` after
  the e-stop's reset goes on, by restarting the current phase's effect. An
  effect cancelled by someone else (a ``stop``, a fault, a replacing request)
  pauses too, resumable at once.
* ``cancel`` stops everything and keeps or releases a held object
  (``mission.cancel_object``). Per-phase timeouts fail the mission with cause
  ``timeout``, naming the phase.
* Every terminal state has an :class:`~.outcome.MissionOutcome` with a
  reason; terminal states absorb every input.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ..drivers.types import Pose2D
from ..manipulation.outcome import Cause as MC
from ..manipulation.outcome import Result as MR
from ..navigation.fallback import FALLBACK_CAUSES
from ..navigation.outcome import Cause as NC
from ..settings import section
from . import actions as A
from . import inputs as I
from .outcome import MissionCause, MissionOutcome, Result
from .phases import GRASPING, Phase, Stage, mission_phase_of

#: navigation causes that mean someone or something else ended the job: pause, not fail
NAV_INTERRUPTED = frozenset({NC.CANCELLED, NC.REJECTED, NC.REPLACED})
MANIP_INTERRUPTED = frozenset({MC.ESTOP, MC.CANCELLED, MC.REJECTED, MC.REPLACED})
#: grasp failures that a new search (and so a fresh approach and view) may overcome: a move that
#: ran out of time or stopped short (a base reposition against furniture, an arm that met the
#: table) and a joint limit are as much about where the robot stood as the empty hand is
MANIP_RESEARCH = frozenset({MC.NOT_HELD, MC.UNCERTAIN, MC.NOT_FOUND, MC.OUT_OF_REACH, MC.NO_POINTS,
                            MC.TIMEOUT, MC.BLOCKED, MC.JOINT_LIMIT})
MANIP_UNGRASPABLE = frozenset({MC.TOO_WIDE, MC.TOO_NARROW, MC.TOO_LOW, MC.TOO_HIGH})
NAV_FAILURE = {NC.NOT_FOUND: MissionCause.NOT_FOUND, NC.UNREACHABLE: MissionCause.UNREACHABLE,
               NC.LOST_TARGET: MissionCause.LOST_TARGET, NC.BLOCKED: MissionCause.BLOCKED,
               NC.TIMEOUT: MissionCause.TIMEOUT, NC.ERROR: MissionCause.ERROR}


@dataclass(frozen=True)
class MissionState:
    """Everything the mission knows, frozen: each step returns a new one.

    ``seq`` is the last effect started and ``awaiting`` what answers it (``nav``, ``manip``
    or empty: nothing; an input for anything else is stale). ``timer_started`` is when the
    current wait began (the per-phase timeout and the hand-over timeout count from it).
    """

    job: int
    config: Any                                  #: the ``[mission]`` settings
    phase: Phase = Phase.LISTEN
    started: float = 0.0
    phase_started: float = 0.0
    timer_started: float = 0.0
    stage: Stage = Stage.NONE
    seq: int = 0
    awaiting: str = ""
    command: I.MissionCommand | None = None
    home: Pose2D | None = None
    nav_mode: str = "mapped"
    #: the mode every leg (the search, the trip to the destination) starts in: the command's
    start_mode: str = "mapped"
    last_sighting: tuple[float, float] | None = None   #: the object's, world frame
    dest_sighting: tuple[float, float] | None = None   #: the person's or the bin's
    #: where grasps found the object out of the arm's reach: the next search's approach ends elsewhere
    avoid: tuple[tuple[float, float], ...] = ()
    #: places that found the bin's tag not in view where its estimate put it
    bin_unseen: int = 0
    researches: int = 0
    fallbacks: int = 0
    grasps: int = 0                              #: grasp jobs started
    grasp_attempt: int = 0                       #: the running grasp job's attempt
    regrasps: int = 0
    pauses: int = 0
    holding: bool = False
    release_requested: bool = False
    released_by: str = ""
    face_seen: bool = False
    paused: bool = False
    estop_latched: bool = False
    pause_reason: str = ""
    outcome: MissionOutcome | None = None

    @property
    def terminal(self) -> bool:
        return self.phase.terminal

    def to_dict(self) -> dict[str, Any]:
        """For ``mission`` status: the job, phase, counters and outcome."""
        return {"job": self.job, "phase": self.phase.value, "stage": self.stage.value,
                "command": None if self.command is None else self.command.to_dict(),
                "home": None if self.home is None else self.home.to_dict(), "nav_mode": self.nav_mode,
                "paused": self.paused, "estop_latched": self.estop_latched, "pause_reason": self.pause_reason,
                "holding": self.holding, "researches": self.researches, "fallbacks": self.fallbacks,
                "grasps": self.grasps, "regrasps": self.regrasps,
                "outcome": None if self.outcome is None else self.outcome.to_dict()}


Step = tuple[MissionState, list]


def start(job: int, config: Any, now: float) -> Step:
    """A new mission in LISTEN; ``config`` is anything :func:`fetchd.settings.section` takes."""
    state = MissionState(job, section(config, "mission"), started=now, phase_started=now, timer_started=now)
    return state, [A.PhaseChanged(job, Phase.LISTEN.value, None, now, 0.0, {})]


def step(state: MissionState, inp: I.Input, now: float) -> Step:
    """The next state and the actions to run, for ``inp`` arriving at ``now``. Pure."""
    if state.terminal:
        return state, []
    handler = _HANDLERS.get(type(inp))
    if handler is None:
        raise TypeError(f"not a mission input: {type(inp).__name__}; inputs are those of fetchd.mission.inputs")
    if isinstance(inp, I.EFFECT_INPUTS) and not _answers(state, inp):
        return state, []
    out: list = []
    return handler(state, inp, now, out), out


# -- bookkeeping ----------------------------------------------------------------------------
def _answers(state: MissionState, inp) -> bool:
    if state.paused or inp.seq != state.seq or not state.awaiting:
        return False
    if isinstance(inp, (I.NavResult, I.NavFallback)):
        return state.awaiting == "nav"
    if isinstance(inp, (I.ManipProgress, I.ManipResult)):
        return state.awaiting == "manip"
    return True


def _enter(s: MissionState, phase: Phase, now: float, out: list, why: str = "") -> MissionState:
    out.append(A.PhaseChanged(s.job, phase.value, s.phase.value, now, now - s.started, _detail(s, why)))
    return dataclasses.replace(s, phase=phase, phase_started=now, timer_started=now, stage=Stage.NONE)


def _detail(s: MissionState, why: str) -> dict[str, Any]:
    d: dict[str, Any] = {"mode": s.nav_mode, "researches": s.researches, "fallbacks": s.fallbacks,
                         "grasps": s.grasps, "regrasps": s.regrasps}
    if why:
        d["why"] = why
    return d


def _effect(s: MissionState, make, awaiting: str, out: list) -> MissionState:
    """Start an effect: a new seq, the action, and what will answer it."""
    seq = s.seq + 1
    out.append(make(seq))
    return dataclasses.replace(s, seq=seq, awaiting=awaiting)


def _recovery(s: MissionState, kind: str, count: int, now: float, detail: str, out: list) -> None:
    out.append(A.Recovery(s.job, kind, now, count, detail))


def _end(s: MissionState, result: Result, cause: MissionCause, reason: str, now: float, out: list,
         detail: str | None = None, say: str | None = None, after_stop: tuple = ()) -> MissionState:
    """Stop (then ``after_stop``: a release), then the terminal transition with its outcome
    (``say`` defaults to the reason)."""
    terminal = {Result.DONE: Phase.DONE, Result.FAILED: Phase.FAILED, Result.CANCELLED: Phase.CANCELLED}[result]
    outcome = MissionOutcome(result, cause, reason, s.phase.value, detail)
    if result is not Result.DONE:
        out.append(A.StopAll(reason))
    out.extend(after_stop)
    out.append(A.Say(say or reason))
    out.append(A.PhaseChanged(s.job, terminal.value, s.phase.value, now, now - s.started,
                              _detail(s, cause.value), outcome))
    return dataclasses.replace(s, phase=terminal, phase_started=now, timer_started=now, stage=Stage.NONE,
                               awaiting="", outcome=outcome)


def _fail(s, cause: MissionCause, reason: str, now: float, out: list, detail: str | None = None,
          say: str | None = None) -> MissionState:
    return _end(s, Result.FAILED, cause, reason, now, out, detail, say)


def _pause(s: MissionState, why: str, now: float, out: list, estop: bool) -> MissionState:
    if s.paused:
        return dataclasses.replace(s, estop_latched=s.estop_latched or estop)
    out.append(A.StopAll(why))
    out.append(A.Say(f"Paused: {why}. " + ("Reset the e-stop, then say resume." if estop else "Say resume to go on.")))
    s = dataclasses.replace(s, pauses=s.pauses + 1)
    _recovery(s, "pause", s.pauses, now, why, out)
    return dataclasses.replace(s, paused=True, estop_latched=s.estop_latched or estop, pause_reason=why,
                               awaiting="")


def _what(s: MissionState) -> str:
    return "the object" if s.command is None else f"the {s.command.object}"


def _approaching_object(s: MissionState) -> bool:
    return s.phase is Phase.SEARCH


def _dest(s: MissionState) -> I.Destination:
    assert s.command is not None
    return s.command.destination


# -- effects of each phase ---------------------------------------------------------------------
def _search(s: MissionState, out: list) -> MissionState:
    target = str(s.command.target)
    return _effect(s, lambda q: A.StartApproach(q, target, s.nav_mode, s.last_sighting, s.avoid), "nav", out)


def _grasp(s: MissionState, out: list) -> MissionState:
    s = dataclasses.replace(s, grasps=s.grasps + 1, grasp_attempt=0)
    target = str(s.command.target)
    return _effect(s, lambda q: A.StartGrasp(q, target), "manip", out)


def _return(s: MissionState, out: list) -> MissionState:
    dest = _dest(s)
    if dest.kind == "home":
        h = s.home
        return _effect(s, lambda q: A.GoTo(q, h.x, h.y, h.theta, "home"), "nav", out)
    target = str(dest.target)
    return _effect(s, lambda q: A.StartApproach(q, target, s.nav_mode, s.dest_sighting), "nav", out)


def _deliver(s: MissionState, out: list) -> MissionState:
    """The first delivery step for the destination (DELIVER is entered, or resumed)."""
    dest = _dest(s)
    if dest.kind == "tag":
        s = dataclasses.replace(s, stage=Stage.PLACING)
        return _effect(s, lambda q: A.PlaceInBin(q, dest.tag_id), "manip", out)
    if dest.kind == "home" and s.config.home_delivery == "floor":
        point = (float(s.config.floor_place_forward), 0.0, 0.0)
        s = dataclasses.replace(s, stage=Stage.PLACING)
        return _effect(s, lambda q: A.PlaceOnFloor(q, point), "manip", out)
    s = dataclasses.replace(s, stage=Stage.POSING)
    return _effect(s, lambda q: A.ArmPose(q, "handover"), "manip", out)


def _release(s: MissionState, why: str, now: float, out: list) -> MissionState:
    out.append(A.Say(f"Letting go of {_what(s)}."))
    s = dataclasses.replace(s, stage=Stage.RELEASING, timer_started=now, released_by=why)
    return _effect(s, lambda q: A.Release(q, why), "manip", out)


def _restart(s: MissionState, now: float, out: list) -> MissionState:
    """Start the current phase's effect again (after a resume)."""
    s = dataclasses.replace(s, timer_started=now)
    if s.phase is Phase.LISTEN:
        return s
    if s.phase is Phase.SEARCH:
        return _search(s, out)
    if s.phase in GRASPING:
        if s.phase is not Phase.PLAN_GRASP:
            s = _enter(s, Phase.PLAN_GRASP, now, out, "resumed: the grasp starts again")
        return _grasp(s, out)
    if s.phase is Phase.RETURN:
        return _return(s, out)
    if s.stage is Stage.AWAITING:
        return s                               # the arm holds the pose: wait again, from now
    if s.stage is Stage.RELEASING:
        return _release(s, s.released_by or "resumed", now, out)
    return _deliver(s, out)


#: a place into a bin that fails so goes back to the bin: its tag not seen again, the bin out of reach
BIN_AGAIN = frozenset({MC.NOT_FOUND, MC.OUT_OF_REACH})


# -- recovery ------------------------------------------------------------------------------------
def _approach_failed(s: MissionState, inp: I.NavResult, now: float, out: list) -> MissionState:
    """A navigation approach (object, person or bin) or the trip home failed."""
    cause = inp.cause
    if cause in NAV_INTERRUPTED:
        return _pause(s, f"navigation {cause.value}: {inp.reason}", now, out, estop=False)
    going_home = s.phase is Phase.RETURN and _dest(s).kind == "home"
    target = _what(s) if _approaching_object(s) else (
        "home" if going_home else f"{_dest(s).name or f'tag {_dest(s).tag_id}'}")
    restart = _search if _approaching_object(s) else _return
    if not going_home and cause is NC.LOST_TARGET and s.researches < s.config.max_researches:
        s = dataclasses.replace(s, researches=s.researches + 1, timer_started=now)
        _recovery(s, "research", s.researches, now, f"lost {target}: {inp.reason}", out)
        out.append(A.Say(f"I lost sight of {target}; looking again."))
        return restart(s, out)
    if (not going_home and s.config.vision_fallback and s.nav_mode == "mapped"
            and cause in FALLBACK_CAUSES):
        s = dataclasses.replace(s, nav_mode="vision", fallbacks=s.fallbacks + 1, timer_started=now)
        _recovery(s, "vision_fallback", s.fallbacks, now, f"mapped approach {cause.value}: {inp.reason}", out)
        out.append(A.Say(f"Looking for {target} by sight alone."))
        return restart(s, out)
    verb = {NC.NOT_FOUND: "could not find", NC.LOST_TARGET: "lost sight of"}.get(cause, "could not reach")
    reason = f"I {verb} {target} ({s.nav_mode} mode, {cause.value}): {inp.reason or 'no reason given'}"
    return _fail(s, NAV_FAILURE[cause], reason, now, out, detail=cause.value,
                 say=f"I {verb} {target}.")


def _grasp_failed(s: MissionState, inp: I.ManipResult, now: float, out: list) -> MissionState:
    cause = inp.cause
    what = _what(s)
    if cause in MANIP_INTERRUPTED:
        return _pause(s, f"the grasp was stopped ({cause.value}): {inp.reason}", now, out,
                      estop=cause is MC.ESTOP)
    if cause in MANIP_RESEARCH:
        if s.researches < s.config.max_researches:
            s = dataclasses.replace(s, researches=s.researches + 1)
            if cause is MC.OUT_OF_REACH and inp.where is not None:
                # out of the arm's reach from where the approach stood (the object deep on its
                # table from this side): the next approach stands elsewhere while it can, in the
                # mode the leg began in (vision mode drives straight back to the same spot: random
                # world 17, after a fallback, three times)
                s = dataclasses.replace(s, avoid=(*s.avoid, inp.where), nav_mode=s.start_mode)
            _recovery(s, "research", s.researches, now, f"grasp {cause.value}: {inp.reason}", out)
            out.append(A.Say(f"I did not get {what}; looking again."))
            s = _enter(s, Phase.SEARCH, now, out, f"grasp {cause.value}")
            return _search(s, out)
        mc = {MC.NOT_FOUND: MissionCause.NOT_FOUND, MC.OUT_OF_REACH: MissionCause.UNREACHABLE,
              MC.NO_POINTS: MissionCause.GRASP_FAILED}.get(cause, MissionCause.NOT_HELD)
        return _fail(s, mc, f"I could not pick up {what} ({cause.value}, after {s.grasps} grasp "
                            f"job{'s' if s.grasps != 1 else ''} and {s.researches} re-search"
                            f"{'es' if s.researches != 1 else ''}): {inp.reason or 'no reason given'}",
                     now, out, detail=cause.value, say=f"I could not pick up {what}.")
    if cause in MANIP_UNGRASPABLE:
        words = cause.value.replace("_", " ")
        part = "arm" if cause is MC.TOO_HIGH else "gripper"
        return _fail(s, MissionCause.UNGRASPABLE, f"I cannot grasp {what}: it is {words} for my {part} "
                     f"({inp.reason or 'no reason given'})", now, out, detail=cause.value,
                     say=f"I cannot grasp {what}: it is {words}.")
    mc = {MC.TIMEOUT: MissionCause.TIMEOUT, MC.ERROR: MissionCause.ERROR}.get(cause, MissionCause.GRASP_FAILED)
    return _fail(s, mc, f"the grasp of {what} failed ({cause.value}): {inp.reason or 'no reason given'}",
                 now, out, detail=cause.value, say=f"I could not pick up {what}.")


def _delivery_failed(s: MissionState, inp: I.ManipResult, now: float, out: list) -> MissionState:
    cause = inp.cause
    if cause in MANIP_INTERRUPTED:
        return _pause(s, f"the delivery was stopped ({cause.value}): {inp.reason}", now, out,
                      estop=cause is MC.ESTOP)
    if cause in BIN_AGAIN and s.stage is Stage.PLACING and _dest(s).kind == "tag":
        # the bin's tag did not come back into view, or the bin is out of reach from here: as for a
        # drop refused at the start, go back to the bin (while re-approaches remain); a tag twice not
        # in view where its estimate says, looked for with the head and with the base turned, says
        # the estimate is wrong (the map moved since it was seen): search for the bin afresh. Once
        # is not enough: withdrawn at the first miss, the estimate was right in random worlds 5
        # and 8, and the search for the bin with the banana in hand ran out of time
        unseen = s.bin_unseen + (cause is MC.NOT_FOUND)
        s = dataclasses.replace(s, bin_unseen=unseen)
        return _reapproach_bin(s, inp.reason, now, out, withdraw=cause is MC.NOT_FOUND and unseen >= 2)
    if cause is MC.STILL_HELD and s.stage is Stage.PLACING:
        # the fingers stopped short when the place opened them, and again after the retreat up:
        # the object is caught between them (random worlds 5 and 14, a banana over the bin's middle,
        # the fingers at 40 and 53 mm of the open 74). A release where the arm now is opens them
        # again, twice, with the object lifted clear of whatever it touched; only a release that
        # fails too ends the mission
        _recovery(s, "release_again", 1, now, f"the place left {_what(s)} in the hand: {inp.reason}", out)
        return _release(s, "the place left it between the fingers", now, out)
    mc = {MC.STILL_HELD: MissionCause.STILL_HELD, MC.TIMEOUT: MissionCause.TIMEOUT,
          MC.ERROR: MissionCause.ERROR}.get(cause, MissionCause.DELIVERY_FAILED)
    step_name = {Stage.PLACING: "place", Stage.POSING: "hand-over pose", Stage.RELEASING: "release"}.get(
        s.stage, "delivery")
    return _fail(s, mc, f"the {step_name} of {_what(s)} failed ({cause.value}): "
                        f"{inp.reason or 'no reason given'}", now, out, detail=cause.value,
                 say=f"I could not deliver {_what(s)}.")


def _reapproach_bin(s: MissionState, reason: str | None, now: float, out: list,
                    withdraw: bool = False) -> MissionState:
    """Back to RETURN for another approach to the bin, while ``max_researches`` allows; else fail.
    ``withdraw``: the bin was not where its estimate says; forget the estimate and the sighting,
    so the approach searches for the tag rather than driving back to the same spot (random
    world 11: three approaches to a bin 2.5 m off by truth, each ending "not in view")."""
    why = reason or "the drop was refused"
    if s.researches >= s.config.max_researches:
        return _fail(s, MissionCause.DELIVERY_FAILED, f"the drop into the bin failed: {why}", now, out,
                     say=f"I could not deliver {_what(s)}.")
    s = dataclasses.replace(s, researches=s.researches + 1, timer_started=now)
    if withdraw:
        out.append(A.Withdraw(str(_dest(s).target), f"not in view where it was placed: {why}"))
        s = dataclasses.replace(s, dest_sighting=None)
    _recovery(s, "reapproach", s.researches, now, f"the drop did not go ahead: {why}", out)
    out.append(A.Say("I need a better look at the bin; going back to it."))
    s = _enter(s, Phase.RETURN, now, out, f"re-approaching the bin: {why}")
    return _return(s, out)


def _delivered(s: MissionState, now: float, out: list) -> MissionState:
    dest = _dest(s)
    s = dataclasses.replace(s, holding=False)
    how = {"tag": f"into the bin at tag {dest.tag_id}", "person": f"to {dest.name}",
           "home": "home, on the floor" if s.stage is Stage.PLACING else "home, handed over"}[dest.kind]
    by = f" (released: {s.released_by})" if s.released_by else ""
    return _end(s, Result.DONE, MissionCause.DELIVERED, f"delivered {_what(s)} {how}{by}", now, out,
                say=f"Here is {_what(s)}." if dest.kind != "tag" else f"I put {_what(s)} in the bin.")


# -- handlers -------------------------------------------------------------------------------------
def _on_command(s: MissionState, inp: I.CommandAccepted, now: float, out: list) -> MissionState:
    if s.phase is not Phase.LISTEN:
        return s
    s = dataclasses.replace(s, command=inp.command, home=inp.home, nav_mode=inp.nav_mode, start_mode=inp.nav_mode)
    out.append(A.Say(f"Bringing {inp.command.describe()}."))
    s = _enter(s, Phase.SEARCH, now, out, "command accepted")
    return s if s.paused else _search(s, out)


def _on_refused(s: MissionState, inp: I.CommandRefused, now: float, out: list) -> MissionState:
    if s.phase is not Phase.LISTEN:
        return s
    return _fail(s, MissionCause.REFUSED, f"no command: {inp.reason or 'no reason given'}", now, out)


def _on_nav_result(s: MissionState, inp: I.NavResult, now: float, out: list) -> MissionState:
    if s.phase is Phase.SEARCH:
        if inp.estimate is not None:
            s = dataclasses.replace(s, last_sighting=inp.estimate)
        if inp.reached:
            s = _enter(s, Phase.PLAN_GRASP, now, out, f"reached {_what(s)}")
            return _grasp(s, out)
        return _approach_failed(s, inp, now, out)
    if s.phase is Phase.RETURN:
        if inp.estimate is not None and _dest(s).kind != "home":
            s = dataclasses.replace(s, dest_sighting=inp.estimate)
        if inp.reached:
            s = _enter(s, Phase.DELIVER, now, out, "reached the destination")
            return _deliver(s, out)
        return _approach_failed(s, inp, now, out)
    return s


def _on_nav_fallback(s: MissionState, inp: I.NavFallback, now: float, out: list) -> MissionState:
    if s.phase not in (Phase.SEARCH, Phase.RETURN) or s.nav_mode == "vision":
        return s
    s = dataclasses.replace(s, nav_mode="vision", fallbacks=s.fallbacks + 1, timer_started=now)
    _recovery(s, "vision_fallback", s.fallbacks, now, f"navigator: {inp.reason}", out)
    return s


def _on_manip_progress(s: MissionState, inp: I.ManipProgress, now: float, out: list) -> MissionState:
    if s.phase not in GRASPING:
        return s
    if inp.attempt > s.grasp_attempt:
        if s.grasp_attempt >= 1:
            s = dataclasses.replace(s, regrasps=s.regrasps + 1)
            _recovery(s, "regrasp", s.regrasps, now, f"grasp attempt {inp.attempt}", out)
        s = dataclasses.replace(s, grasp_attempt=inp.attempt)
    phase = mission_phase_of(inp.phase)
    if phase is not None and phase is not s.phase:
        s = _enter(s, phase, now, out, f"grasp {inp.phase}")
    return s


def _on_manip_result(s: MissionState, inp: I.ManipResult, now: float, out: list) -> MissionState:
    if s.phase in GRASPING:
        if inp.result is MR.HELD:
            s = dataclasses.replace(s, holding=True)
            out.append(A.Say(f"I have {_what(s)}."))
            # the trip to the destination starts in the command's mode again: a fallback to vision
            # was for the object's search, and a bin or a person seen while searching is on the map
            # (perception keeps confirmed sightings), where vision mode would have to find it again
            # by roaming; that leg's own failure falls back again
            s = dataclasses.replace(s, nav_mode=s.start_mode)
            s = _enter(s, Phase.RETURN, now, out, "held")
            return _return(s, out)
        if inp.cause is not None:
            return _grasp_failed(s, inp, now, out)
        return s
    if s.phase is not Phase.DELIVER:
        return s
    if inp.cause is not None:
        return _delivery_failed(s, inp, now, out)
    if s.stage in (Stage.PLACING, Stage.RELEASING) and inp.result is MR.PLACED:
        return _delivered(s, now, out)
    if s.stage is Stage.POSING and inp.result is MR.REACHED:
        s = dataclasses.replace(s, stage=Stage.AWAITING, timer_started=now, awaiting="")
        if s.release_requested:
            return _release(s, "release requested", now, out)
        out.append(A.Say(f"Here is {_what(s)}: take it."))
        return s
    return s


def _on_refused_effect(s: MissionState, inp: I.EffectRefused, now: float, out: list) -> MissionState:
    if inp.lost:
        return _dropped(s, inp.reason, inp.where, now, out)
    if s.phase is Phase.DELIVER and s.stage is Stage.PLACING and _dest(s).kind == "tag":
        # the drop needs the bin's tag in view and the bin in reach (placing refuses an old sighting,
        # since the map may have moved since): go back to the bin, which sights the tag again
        return _reapproach_bin(s, inp.reason, now, out)
    return _fail(s, MissionCause.REFUSED, f"{s.phase.value}: the request could not start: "
                 f"{inp.reason or 'no reason given'}", now, out, say=f"I could not go on with {_what(s)}.")


def carrying(s: MissionState) -> bool:
    """Whether the mission is on its way with the object in the hand (and not paused): when a drop
    noticed by the runner's watch (:class:`~.inputs.ObjectLost`) means something."""
    return not s.terminal and not s.paused and s.holding and s.phase is Phase.RETURN


def _on_object_lost(s: MissionState, inp: I.ObjectLost, now: float, out: list) -> MissionState:
    return _dropped(s, inp.reason, inp.where, now, out) if carrying(s) else s


def _dropped(s: MissionState, reason: str, where: tuple[float, float] | None, now: float,
             out: list) -> MissionState:
    """The object fell out of the hand on the way: it lies near where the robot is (``where``,
    which becomes the sighting the search starts from: the navigator looks there with the head
    down first), most likely on open floor (easier to grasp than where it was found), so it is
    searched for and picked up again while ``max_researches`` allows; else the mission fails
    ``dropped``. Why not fail at once: in the simulator's random worlds 2, 6 and 8 a fetch to a
    bin or a person ended so, with the object on the floor a few metres from the robot."""
    # (the object lies somewhere new: where grasps found it out of reach no longer says anything)
    s = dataclasses.replace(s, holding=False, last_sighting=where or s.last_sighting, avoid=())
    if s.researches >= s.config.max_researches:
        return _fail(s, MissionCause.DROPPED, f"I dropped {_what(s)} on the way: {reason}", now, out,
                     say=f"I dropped {_what(s)} on the way.")
    s = dataclasses.replace(s, researches=s.researches + 1, nav_mode=s.start_mode, timer_started=now)
    _recovery(s, "pick_up_again", s.researches, now, f"dropped on the way: {reason}", out)
    out.append(A.Say(f"I dropped {_what(s)}; picking it up again."))
    s = _enter(s, Phase.SEARCH, now, out, "dropped on the way")
    return _search(s, out)


def _on_face(s: MissionState, inp: I.FaceRecognised, now: float, out: list) -> MissionState:
    if s.phase is not Phase.RETURN or _dest(s).kind != "person":
        return s
    if inp.name.casefold() != _dest(s).name.casefold():
        return s
    if inp.position is not None:
        s = dataclasses.replace(s, dest_sighting=inp.position)
    if not s.face_seen:
        s = dataclasses.replace(s, face_seen=True)
        out.append(A.Say(f"Hello {_dest(s).name}."))
    return s


def _on_release(s: MissionState, inp, now: float, out: list) -> MissionState:
    if s.paused or s.phase is not Phase.DELIVER:
        return s
    why = "pulled" if isinstance(inp, I.Pull) else "release requested"
    if s.stage is Stage.AWAITING:
        return _release(s, why, now, out)
    if s.stage is Stage.POSING and isinstance(inp, I.ReleaseRequest):
        return dataclasses.replace(s, release_requested=True)
    return s


def _on_estop(s: MissionState, inp: I.EStop, now: float, out: list) -> MissionState:
    return _pause(s, f"e-stop: {inp.reason}", now, out, estop=True)


def _on_estop_reset(s: MissionState, inp: I.EStopReset, now: float, out: list) -> MissionState:
    if not s.estop_latched:
        return s
    if s.paused:
        out.append(A.Say("The e-stop is reset. Say resume to go on."))
    return dataclasses.replace(s, estop_latched=False)


def _on_resume(s: MissionState, inp: I.Resume, now: float, out: list) -> MissionState:
    if not s.paused:
        return s
    if s.estop_latched:
        out.append(A.Say("The e-stop is still latched: reset it before resume."))
        return s
    s = dataclasses.replace(s, paused=False, pause_reason="")
    _recovery(s, "resume", s.pauses, now, f"resumed in {s.phase.value}", out)
    return _restart(s, now, out)


def _on_cancel(s: MissionState, inp: I.Cancel, now: float, out: list) -> MissionState:
    why = f"cancelled in {s.phase.value}" + (f": {inp.reason}" if inp.reason else "")
    if not s.holding:
        return _end(s, Result.CANCELLED, MissionCause.CANCELLED, why, now, out, say="Cancelled.")
    if s.config.cancel_object == "release" and not s.estop_latched:
        # the release comes after the stop, which would otherwise cancel it
        s = dataclasses.replace(s, seq=s.seq + 1, holding=False, released_by="cancelled")
        return _end(s, Result.CANCELLED, MissionCause.CANCELLED, f"{why}; released {_what(s)}", now, out,
                    say=f"Cancelled; letting go of {_what(s)}.", after_stop=(A.Release(s.seq, "cancelled"),))
    kept = "the e-stop is latched" if s.config.cancel_object == "release" else "mission.cancel_object = keep"
    return _end(s, Result.CANCELLED, MissionCause.CANCELLED, f"{why}; still holding {_what(s)} ({kept})",
                now, out, say=f"Cancelled; I still hold {_what(s)}.")


def _on_tick(s: MissionState, inp: I.Tick, now: float, out: list) -> MissionState:
    if s.paused:
        return s
    waited = now - s.timer_started
    if s.stage is Stage.AWAITING:
        if waited >= s.config.handover_release_timeout:
            return _release(s, f"nobody took it within {s.config.handover_release_timeout:g} s", now, out)
        return s
    key = s.phase.config_key
    limit = getattr(s.config, key)
    if waited > limit:
        return _fail(s, MissionCause.TIMEOUT, f"{s.phase.value} ran past mission.{key} = {limit:g} s",
                     now, out, detail=s.phase.value, say=f"I ran out of time in {s.phase.value.lower()}.")
    return s


_HANDLERS = {
    I.CommandAccepted: _on_command, I.CommandRefused: _on_refused, I.NavResult: _on_nav_result,
    I.NavFallback: _on_nav_fallback, I.ManipProgress: _on_manip_progress, I.ManipResult: _on_manip_result,
    I.EffectRefused: _on_refused_effect, I.ObjectLost: _on_object_lost, I.FaceRecognised: _on_face, I.ReleaseRequest: _on_release,
    I.Pull: _on_release, I.EStop: _on_estop, I.EStopReset: _on_estop_reset, I.Resume: _on_resume,
    I.Cancel: _on_cancel, I.Tick: _on_tick,
}
