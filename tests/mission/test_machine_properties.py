"""The mission machine on random input sequences (hypothesis, derandomised).

Whatever arrives, in whatever order: the machine never raises, is always in a
defined phase and stage, reports every transition as a PhaseChanged chain the
journal can follow, ends every terminal state with a reason and a cause,
absorbs every input once terminal, starts no motion while paused, and never
waits forever (a long enough tick ends every mission that is not paused).
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fetchd.manipulation.outcome import Cause as ManipCause
from fetchd.mission import actions as A
from fetchd.mission import inputs as I
from fetchd.mission import machine as M
from fetchd.mission.outcome import MissionCause, Result
from fetchd.mission.phases import MANIP_PHASES, TERMINAL, Phase, Stage
from fetchd.navigation.outcome import Cause as NavCause

from .machine_helpers import HOME, command

CONFIGS = [{}, {"cancel_object": "release"}, {"home_delivery": "handover"},
           {"max_researches": 0, "vision_fallback": False}, {"max_researches": 3, "search_timeout": 20.0}]
COMMANDS = [command("banana", "tag", tag_id=2), command("cup", "home"),
            command("bottle", "person", name="Alice")]
MANIP_PAIRS = ([("held", None), ("placed", None), ("reached", None), ("not_held", "not_held"),
                ("not_held", "uncertain")] + [("failed", c.value) for c in ManipCause])
PROGRESS = [*MANIP_PHASES, "approach", "place_open"]

own_seq = st.sampled_from([True, True, True, False])
other_seq = st.integers(0, 8)


def _seq(state, own, other):
    return state.seq if own else other


@st.composite
def makers(draw):
    """One input as a function of the state (so most effect inputs answer the awaited effect)."""
    kind = draw(st.sampled_from(["accept", "accept", "refused", *["answer"] * 12, "nav", "nav", "fallback",
                                 "progress", "progress", "manip", "manip", "effect_refused", "lost", "face", "release",
                                 "pull", "estop", "estop", "reset", "reset", "resume", "resume", "cancel", "tick", "tick"]))
    own, other = draw(own_seq), draw(other_seq)
    if kind == "answer":
        cmd = draw(st.sampled_from(COMMANDS))
        return lambda s: success(s, cmd)
    if kind == "accept":
        cmd, mode = draw(st.sampled_from(COMMANDS)), draw(st.sampled_from(["mapped", "vision"]))
        return lambda s: I.CommandAccepted(cmd, HOME, mode)
    if kind == "refused":
        return lambda s: I.CommandRefused("empty transcript")
    if kind == "nav":
        reached = draw(st.booleans())
        cause = None if reached else draw(st.sampled_from([c.value for c in NavCause]))
        est = draw(st.sampled_from([None, (1.0, 2.0)]))
        return lambda s: I.NavResult(_seq(s, own, other), reached, cause, "why", est)
    if kind == "fallback":
        return lambda s: I.NavFallback(_seq(s, own, other), "not_found")
    if kind == "progress":
        phase, attempt = draw(st.sampled_from(PROGRESS)), draw(st.integers(1, 4))
        return lambda s: I.ManipProgress(_seq(s, own, other), phase, attempt)
    if kind == "manip":
        result, cause = draw(st.sampled_from(MANIP_PAIRS))
        return lambda s: I.ManipResult(_seq(s, own, other), result, cause, "why")
    if kind == "effect_refused":          # rarely the awaited effect's: it ends the mission at once
        own = draw(st.sampled_from([True, False, False, False]))
        return lambda s: I.EffectRefused(_seq(s, own, other), "busy")
    if kind == "lost":
        return lambda s: I.ObjectLost("the fingers closed on nothing")
    if kind == "face":
        name = draw(st.sampled_from(["Alice", "bob"]))
        return lambda s: I.FaceRecognised(name, (3.0, 3.0))
    simple = {"release": I.ReleaseRequest, "pull": I.Pull, "estop": I.EStop, "reset": I.EStopReset,
              "resume": I.Resume, "cancel": I.Cancel, "tick": I.Tick}[kind]
    return lambda s: simple()


def success(s: M.MissionState, cmd: I.MissionCommand):
    """The input that answers the awaited effect the way it succeeds (so sequences get deep)."""
    if s.phase is Phase.LISTEN:
        return I.CommandAccepted(cmd, HOME)
    if s.phase in (Phase.SEARCH, Phase.RETURN):
        return I.NavResult(s.seq, True, None, "reached", (2.0, 1.0))
    if s.phase is Phase.DELIVER and s.stage is Stage.POSING:
        return I.ManipResult(s.seq, "reached", None, "pose")
    if s.phase is Phase.DELIVER and s.stage is Stage.AWAITING:
        return I.Pull()
    if s.phase is Phase.DELIVER:
        return I.ManipResult(s.seq, "placed", None, "open")
    if s.phase is Phase.PLAN_GRASP and s.grasp_attempt == 0:
        return I.ManipProgress(s.seq, "look", 1)
    return I.ManipResult(s.seq, "held", None, "held")


steps = st.lists(st.tuples(st.sampled_from([0.5] * 8 + [0.0, 5.0, 40.0, 400.0]), makers()),
                 min_size=10, max_size=60)


def check_step(old: M.MissionState, inp, new: M.MissionState, acts: list) -> None:
    assert isinstance(new.phase, Phase) and isinstance(new.stage, Stage)
    assert new.stage is Stage.NONE or new.phase is Phase.DELIVER
    if old.terminal:
        assert new is old and acts == []
        return
    # every transition is one PhaseChanged, chained from the old phase to the new one
    changes = [a for a in acts if isinstance(a, A.PhaseChanged)]
    prev = old.phase.value
    for c in changes:
        assert c.previous == prev and c.job == old.job
        assert (c.outcome is not None) == (Phase(c.phase) in TERMINAL)
        prev = c.phase
    assert prev == new.phase.value
    # effects get fresh, increasing seqs
    seqs = [a.seq for a in acts if isinstance(a, A.EFFECTS)]
    assert seqs == sorted(set(seqs)) and all(q > old.seq for q in seqs)
    assert new.seq >= old.seq and (not seqs or new.seq == seqs[-1])
    # nothing moves while paused (or once paused in this step), except a release
    moving = [a for a in acts if A.is_motion(a) and not isinstance(a, A.Release)]
    resumed = isinstance(inp, I.Resume) and old.paused and not new.paused
    if (old.paused and not resumed) or new.paused:
        assert not moving, (old, inp, acts)
    if new.paused:
        assert new.awaiting == ""
    if new.terminal:
        out = new.outcome
        assert out is not None and out.reason.strip() and isinstance(out.cause, MissionCause)
        assert (new.phase is Phase.DONE) == (out.result is Result.DONE)
        assert {Phase.FAILED: Result.FAILED, Phase.CANCELLED: Result.CANCELLED,
                Phase.DONE: Result.DONE}[new.phase] is out.result
        assert new.awaiting == "" and not moving
        assert changes and changes[-1].outcome == out
        if new.phase is not Phase.DONE:
            assert any(isinstance(a, A.StopAll) for a in acts)
    else:
        assert new.outcome is None


def check_no_endless_wait(state: M.MissionState, now: float) -> None:
    """Not paused and not terminal: two long ticks end it (the second for a held-out object's
    release after the hand-over timeout)."""
    if state.terminal or state.paused:
        return
    s, _ = M.step(state, I.Tick(), now + 4000.0)
    s, _ = M.step(s, I.Tick(), now + 8000.0)
    assert s.terminal, s


@settings(max_examples=250, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(config=st.sampled_from(CONFIGS), sequence=steps)
def test_random_inputs_keep_every_invariant(config, sequence):
    now = 0.0
    state, first = M.start(3, config, now)
    assert [type(a) for a in first] == [A.PhaseChanged]
    for dt, make in sequence:
        now += dt
        inp = make(state)
        new, acts = M.step(state, inp, now)
        check_step(state, inp, new, acts)
        state = new
        check_no_endless_wait(state, now)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(config=st.sampled_from(CONFIGS), sequence=steps, cmd=st.sampled_from(COMMANDS))
def test_a_mission_fed_its_expected_answers_first_can_always_finish(config, sequence, cmd):
    """After any prefix of noise that leaves it running and unpaused, answering each effect the
    way it succeeds drives the mission to DONE (or to a timeout the noise already ran down)."""
    now = 0.0
    state, _ = M.start(3, config, now)
    state, _ = M.step(state, I.CommandAccepted(cmd, HOME), now)
    for dt, make in sequence:
        now += min(dt, 5.0)
        new, acts = M.step(state, make(state), now)
        if new.terminal or new.paused:
            break
        state = new
    if state.terminal or state.paused:
        return
    for _ in range(12):
        now += 0.1
        if state.phase in (Phase.SEARCH, Phase.RETURN):
            inp = I.NavResult(state.seq, True, None, "reached")
        elif state.phase is Phase.DELIVER and state.stage is Stage.POSING:
            inp = I.ManipResult(state.seq, "reached", None, "pose")
        elif state.phase is Phase.DELIVER and state.stage is Stage.AWAITING:
            inp = I.ReleaseRequest()
        elif state.phase is Phase.DELIVER:
            inp = I.ManipResult(state.seq, "placed", None, "open")
        else:
            inp = I.ManipResult(state.seq, "held", None, "held")
        state, _ = M.step(state, inp, now)
        if state.terminal:
            break
    assert state.phase is Phase.DONE, state
