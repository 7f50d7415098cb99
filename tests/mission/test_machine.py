"""The mission machine on scripted input sequences: each destination, each recovery, timeouts,
e-stop, cancel, and the inputs' own validation."""

from __future__ import annotations

import pytest

from fetchd.mission import actions as A
from fetchd.mission import inputs as I
from fetchd.mission import machine as M
from fetchd.mission.outcome import MissionCause, Result
from fetchd.mission.phases import Phase, Stage

from .machine_helpers import HOME, Run, command

GRASP_PHASES = ["PLAN_GRASP", "PRE_GRASP", "GRASP", "VERIFY_GRASP"]


def test_fetch_to_a_tag_bin_runs_every_phase_in_order():
    run = Run()
    acts = run.accept(command("banana", "tag", tag_id=2))
    approach = run.one(A.StartApproach)
    assert (approach.target, approach.mode, approach.seq) == ("banana", "mapped", 1)
    assert run.one(A.Say).text == "Bringing the banana to tag 2."
    run.grasp_to_held()
    assert run.state.holding and run.state.phase is Phase.RETURN
    to_bin = run.one(A.StartApproach)
    assert to_bin.target == "tag:2"
    run.feed(I.NavResult(run.seq, True, None, "reached the bin"))
    assert run.one(A.PlaceInBin).tag_id == 2 and run.state.stage is Stage.PLACING
    run.feed(I.ManipResult(run.seq, "placed", None, "opened"))
    assert run.phases() == ["LISTEN", "SEARCH", *GRASP_PHASES, "RETURN", "DELIVER", "DONE"]
    out = run.state.outcome
    assert (out.result, out.cause, out.phase) == (Result.DONE, MissionCause.DELIVERED, "DELIVER")
    assert "tag 2" in out.reason and not run.state.holding
    assert not run.of(A.StopAll)
    assert acts[0] == A.Say("Bringing the banana to tag 2.")


def test_a_drop_refused_for_an_old_tag_sighting_goes_back_to_the_bin_then_gives_up():
    """Placing refuses a drop whose tag was not seen in the last seconds (the map may have moved
    since): the mission re-approaches the bin, which sights the tag again, as often as it may
    re-search; then it fails, naming the refusal."""
    run = Run({"max_researches": 1})
    run.accept(command("banana", "tag", tag_id=2))
    run.grasp_to_held()
    run.feed(I.NavResult(run.seq, True, None, "reached the bin"))
    run.one(A.PlaceInBin)
    run.feed(I.EffectRefused(run.seq, "place: tag:2 was last seen 7.5 s ago"))
    assert run.state.phase is Phase.RETURN and run.state.holding and run.state.researches == 1
    assert run.one(A.StartApproach).target == "tag:2"
    assert run.one(A.Recovery).kind == "reapproach"
    run.feed(I.NavResult(run.seq, True, None, "reached the bin"))
    run.one(A.PlaceInBin)
    run.feed(I.EffectRefused(run.seq, "place: tag:2 was last seen 6.0 s ago"))
    assert run.state.phase is Phase.FAILED and run.state.outcome.cause is MissionCause.DELIVERY_FAILED
    assert "last seen 6.0 s ago" in run.state.outcome.reason
    assert run.phases() == ["LISTEN", "SEARCH", *GRASP_PHASES, "RETURN", "DELIVER", "RETURN", "DELIVER", "FAILED"]


@pytest.mark.parametrize("cause", ["not_found", "out_of_reach"])
def test_a_drop_whose_tag_stays_out_of_view_or_out_of_reach_goes_back_to_the_bin(cause):
    """The place looked where the tag was and did not see it again (or the bin is out of the
    arm's reach from where the approach stopped): back to the bin, as for a refused drop; any
    other place failure ends the mission (here with a re-approach still left)."""
    run = Run({"max_researches": 2})
    run.accept(command("banana", "tag", tag_id=2))
    run.grasp_to_held()
    run.feed(I.NavResult(run.seq, True, None, "reached the bin", estimate=(3.0, 1.0)))
    run.one(A.PlaceInBin)
    assert run.state.dest_sighting == (3.0, 1.0)
    run.feed(I.ManipResult(run.seq, "failed", cause, "place: tag:2 is not in view after looking 4 s"))
    assert run.state.phase is Phase.RETURN and run.state.holding and run.state.researches == 1
    again = run.one(A.StartApproach)
    assert again.target == "tag:2" and again.near == (3.0, 1.0) and not run.of(A.Withdraw)
    if cause == "not_found":
        # twice not in view where its estimate put it: the estimate is forgotten and the approach
        # searches afresh, with no sighting to start from; a bin out of reach keeps its estimate
        run.feed(I.NavResult(run.seq, True, None, "reached the bin", estimate=(3.0, 1.0)))
        run.one(A.PlaceInBin)
        run.feed(I.ManipResult(run.seq, "failed", cause, "place: tag:2 is not in view after looking 4 s"))
        again = run.one(A.StartApproach)
        assert [w.target for w in run.of(A.Withdraw)] == ["tag:2"] and again.near is None
        assert run.state.dest_sighting is None and run.state.researches == 2
        return
    run.feed(I.NavResult(run.seq, True, None, "reached the bin"))
    run.one(A.PlaceInBin)
    run.feed(I.ManipResult(run.seq, "failed", "blocked", "place_lower: the arm stopped"))
    assert run.state.phase is Phase.FAILED and run.state.outcome.cause is MissionCause.DELIVERY_FAILED


@pytest.mark.parametrize("dest", [dict(kind="tag", tag_id=2), dict(kind="home")])
def test_an_object_found_gone_at_the_delivery_is_picked_up_again_then_ends_dropped(dest):
    """The place finds the hand empty: never delivered. While re-searches remain the object is
    searched for (it lies near, on the floor) and grasped again, then carried on; with none left
    the mission ends ``dropped``."""
    run = Run({"max_researches": 1})
    run.accept(command("banana", **dest))
    run.grasp_to_held()
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    said = run.feed(I.EffectRefused(run.seq, "place: the fingers have closed to 35 mm", lost=True))
    assert run.state.phase is Phase.SEARCH and not run.state.holding and run.state.researches == 1
    assert run.one(A.StartApproach).target == "banana"
    assert any(isinstance(a, A.Say) and "picking it up again" in a.text for a in said)
    run.grasp_to_held()
    assert run.state.phase is Phase.RETURN and run.state.holding
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    run.feed(I.EffectRefused(run.seq, "place: the fingers have closed to 35 mm", lost=True))
    out = run.state.outcome
    assert run.state.phase is Phase.FAILED and out.cause is MissionCause.DROPPED
    assert "dropped the banana on the way" in out.reason and not run.state.holding


def test_a_drop_noticed_on_the_way_goes_back_for_the_object_at_once():
    """The runner's watch feeds ObjectLost while RETURN carries the object: the trip stops and the
    object is searched for again (in the command's mode); outside RETURN it means nothing."""
    run = Run({"max_researches": 2})
    run.accept(command("banana", "person", name="alice"))
    assert run.feed(I.ObjectLost("the fingers closed on nothing")) == []          # SEARCH: not held
    run.grasp_to_held()
    assert run.state.phase is Phase.RETURN
    run.feed(I.ObjectLost("on the way: the fingers closed to 30 mm", where=(3.5, -2.0)))
    assert run.state.phase is Phase.SEARCH and not run.state.holding
    search = run.one(A.StartApproach)
    assert search.target == "banana" and run.state.nav_mode == "mapped"
    assert search.near == (3.5, -2.0)           # it fell near where the robot was, not where it was found
    assert run.feed(I.ObjectLost("again")) == [] and run.state.researches == 1


def test_a_drop_found_at_the_delivery_is_searched_for_where_the_robot_stands():
    run = Run({"max_researches": 1})
    run.accept(command("banana", kind="tag", tag_id=2))
    run.grasp_to_held()
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    run.feed(I.EffectRefused(run.seq, "place: the fingers have closed to 35 mm", lost=True, where=(1.0, 4.0)))
    assert run.state.phase is Phase.SEARCH and run.one(A.StartApproach).near == (1.0, 4.0)


@pytest.mark.parametrize("where", [(float("nan"), 1.0), ("a", 2.0), (1.0,)])
def test_a_drop_position_that_is_not_a_finite_point_is_refused_where_it_is_built(where):
    with pytest.raises(ValueError, match="drop position"):
        I.ObjectLost("gone", where=where)


def test_home_delivery_goes_to_the_pose_at_command_time_and_places_on_the_floor():
    run = Run({"floor_place_forward": 0.4})
    run.accept(command("cup", "home"))
    run.grasp_to_held()
    go = run.one(A.GoTo)
    assert (go.x, go.y, go.theta) == (HOME.x, HOME.y, HOME.theta)
    run.feed(I.NavResult(run.seq, True, None, "home"))
    assert run.one(A.PlaceOnFloor).point == (0.4, 0.0, 0.0)
    run.feed(I.ManipResult(run.seq, "placed", None, "on the floor"))
    assert run.state.phase is Phase.DONE and "on the floor" in run.state.outcome.reason


def test_home_handover_releases_after_the_timeout_when_nobody_takes_it():
    run = Run({"home_delivery": "handover", "handover_release_timeout": 20.0, "deliver_timeout": 5.0})
    run.accept(command("cup", "home"))
    run.grasp_to_held()
    run.feed(I.NavResult(run.seq, True, None, "home"))
    assert run.one(A.ArmPose).name == "handover"
    run.feed(I.ManipResult(run.seq, "reached", None, "pose"))
    assert run.state.stage is Stage.AWAITING
    # the deliver_timeout (5 s) does not apply while the object is held out; the hand-over one does
    assert run.feed(I.Tick(), dt=19.0) == [] and run.state.stage is Stage.AWAITING
    run.feed(I.Tick(), dt=1.5)
    assert run.one(A.Release).seq == run.seq and run.state.stage is Stage.RELEASING
    run.feed(I.ManipResult(run.seq, "placed", None, "open"))
    assert run.state.phase is Phase.DONE and "nobody took it within 20 s" in run.state.outcome.reason


@pytest.mark.parametrize("trigger", [I.ReleaseRequest(), I.Pull()])
def test_person_delivery_releases_on_request_or_a_pull(trigger):
    run = Run()
    run.accept(command("bottle", "person", name="Alice"))
    run.grasp_to_held()
    assert run.one(A.StartApproach).target == "person:Alice"
    run.feed(I.FaceRecognised("alice", (4.0, 4.0)))
    assert run.one(A.Say).text == "Hello Alice." and run.state.dest_sighting == (4.0, 4.0)
    assert run.feed(I.FaceRecognised("Alice")) == []          # greeted once
    assert run.feed(I.FaceRecognised("Bob")) == []
    run.feed(I.NavResult(run.seq, True, None, "at hand-over distance"))
    run.feed(I.ManipResult(run.seq, "reached", None, "pose"))
    assert run.feed(I.Tick()) == []
    run.feed(trigger)
    assert run.one(A.Release).why == ("pulled" if isinstance(trigger, I.Pull) else "release requested")
    run.feed(I.ManipResult(run.seq, "placed", None, "open"))
    assert run.state.phase is Phase.DONE and "to Alice" in run.state.outcome.reason


def test_a_release_asked_for_before_the_pose_is_reached_happens_once_it_is():
    run = Run()
    run.accept(command("bottle", "person", name="alice"))
    run.grasp_to_held()
    run.feed(I.NavResult(run.seq, True, None, "there"))
    assert run.feed(I.ReleaseRequest()) == []
    assert run.feed(I.Pull()) == []          # a pull means nothing before the object is held out
    run.feed(I.ManipResult(run.seq, "reached", None, "pose"))
    assert run.one(A.Release).why == "release requested"


@pytest.mark.parametrize("released", [True, False])
def test_a_place_that_leaves_the_object_in_the_gripper_releases_once_more(released):
    """The fingers stopped short on the place and after its retreat: a release where the arm is
    opens them again; it delivers if they open, and only its own failure ends the mission."""
    run = Run()
    run.accept()
    run.grasp_to_held()
    run.feed(I.NavResult(run.seq, True, None, "bin"))
    run.feed(I.ManipResult(run.seq, "failed", "still_held", "fingers stopped at 30 mm"))
    assert run.state.phase is Phase.DELIVER and run.state.stage is Stage.RELEASING and run.state.holding
    assert run.one(A.Recovery).kind == "release_again" and not run.of(A.StopAll)
    run.one(A.Release)
    if released:
        run.feed(I.ManipResult(run.seq, "placed", None, "released where the arm is (open 2 times)"))
        assert run.state.phase is Phase.DONE and not run.state.holding
        assert "released: the place left it between the fingers" in run.state.outcome.reason
        return
    run.feed(I.ManipResult(run.seq, "failed", "still_held", "fingers stopped at 30 mm after 2 opens"))
    out = run.state.outcome
    assert (run.state.phase, out.cause, out.detail) == (Phase.FAILED, MissionCause.STILL_HELD, "still_held")
    assert run.of(A.StopAll)


# -- recovery: navigation -------------------------------------------------------------------
def test_a_mapped_search_that_fails_goes_on_in_vision_mode_then_fails_not_found():
    run = Run()
    run.accept()
    first = run.seq
    run.feed(I.NavResult(first, False, "not_found", "no frontier left"))
    again = run.one(A.StartApproach)
    assert (again.mode, again.seq) == ("vision", first + 1)
    assert run.one(A.Recovery).kind == "vision_fallback" and run.state.nav_mode == "vision"
    assert run.state.phase is Phase.SEARCH
    run.feed(I.NavResult(run.seq, False, "not_found", "turned a full circle everywhere"))
    out = run.state.outcome
    assert (run.state.phase, out.cause, out.detail) == (Phase.FAILED, MissionCause.NOT_FOUND, "not_found")
    assert "vision mode" in out.reason and run.one(A.Say).text == "I could not find the banana."
    assert run.of(A.StopAll)


def test_without_the_fallback_a_mapped_failure_ends_the_mission():
    run = Run({"vision_fallback": False})
    run.accept()
    run.feed(I.NavResult(run.seq, False, "unreachable", "no path"))
    assert run.state.outcome.cause is MissionCause.UNREACHABLE


def test_the_trip_to_the_destination_starts_mapped_again_after_the_search_fell_back():
    """The fallback was for the object's search; the bin or person seen while searching is on the
    map, so the return starts in the command's mode and falls back again on its own failure."""
    run = Run()
    run.accept(command("bottle", "person", name="alice"))
    run.feed(I.NavResult(run.seq, False, "unreachable", "grid noise"))
    assert run.one(A.StartApproach).mode == "vision"
    run.grasp_to_held()
    assert run.one(A.StartApproach).mode == "mapped" and run.state.nav_mode == "mapped"
    run.feed(I.NavResult(run.seq, False, "not_found", "explored, no alice"))
    assert run.one(A.StartApproach).mode == "vision"
    assert run.state.phase is Phase.RETURN and run.state.fallbacks == 2


def test_a_vision_command_returns_in_vision_mode():
    run = Run()
    run.accept(command("bottle", "person", name="alice"), mode="vision")
    run.grasp_to_held()
    assert run.one(A.StartApproach).mode == "vision"


def test_the_navigators_own_fallback_is_followed_without_a_new_effect():
    run = Run()
    run.accept()
    seq = run.seq
    acts = run.feed(I.NavFallback(seq, "not_found"))
    assert [type(a) for a in acts] == [A.Recovery] and run.state.nav_mode == "vision"
    run.feed(I.NavResult(seq, True, None, "reached"))      # the same job, now in vision mode
    assert run.state.phase is Phase.PLAN_GRASP


def test_a_target_lost_during_the_approach_is_searched_for_again_from_its_sighting():
    run = Run({"max_researches": 1})
    run.accept(mode="vision")
    run.feed(I.NavResult(run.seq, False, "lost_target", "out of view 5 s", estimate=(2.0, 3.0)))
    again = run.one(A.StartApproach)
    assert (again.mode, again.near) == ("vision", (2.0, 3.0))
    assert run.one(A.Recovery).kind == "research" and run.state.researches == 1
    run.feed(I.NavResult(run.seq, False, "lost_target", "again"))
    assert run.state.outcome.cause is MissionCause.LOST_TARGET


def test_a_trip_home_that_fails_is_not_retried_in_vision_mode():
    run = Run()
    run.accept(command("cup", "home"))
    run.grasp_to_held()
    run.feed(I.NavResult(run.seq, False, "unreachable", "no path home"))
    assert run.state.outcome.cause is MissionCause.UNREACHABLE and "home" in run.state.outcome.reason


# -- recovery: grasping ----------------------------------------------------------------------
def test_a_grasp_out_of_reach_searches_again_to_stand_somewhere_else():
    """Random worlds 8 and 17: a banana deep on its table from the side the approach came to;
    three grasps from there ended out of reach. Each such failure's stand spot goes with the
    next search's approach, which ends away from them while it can; other failures add none."""
    run = Run({"max_researches": 3})
    run.accept()
    run.feed(I.NavResult(run.seq, True, None, "reached", estimate=(5.0, -1.0)))
    run.feed(I.ManipResult(run.seq, "failed", "out_of_reach", "needs the arm stretched 0.525 m",
                           where=(4.5, -1.0)))
    again = run.one(A.StartApproach)
    assert run.state.phase is Phase.SEARCH and again.avoid == ((4.5, -1.0),) and again.near == (5.0, -1.0)
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    run.feed(I.ManipResult(run.seq, "failed", "out_of_reach", "still too far", where=(5.0, -0.5)))
    assert run.one(A.StartApproach).avoid == ((4.5, -1.0), (5.0, -0.5))
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    run.feed(I.ManipResult(run.seq, "not_held", "not_held", "empty", where=(5.5, -1.0)))
    assert run.one(A.StartApproach).avoid == ((4.5, -1.0), (5.0, -0.5)), "a miss says nothing of reach"


def test_a_grasp_out_of_reach_after_a_vision_fallback_searches_again_in_mapped_mode():
    """Vision mode drives straight at the object, back to the stand spot that was out of reach
    (random world 17: three times); the mapped mode the leg began in can choose another."""
    run = Run({"max_researches": 2})
    run.accept()
    run.feed(I.NavFallback(run.seq, "unreachable"))
    assert run.state.nav_mode == "vision"
    run.feed(I.NavResult(run.seq, True, None, "reached", estimate=(5.0, -1.0)))
    run.feed(I.ManipResult(run.seq, "failed", "out_of_reach", "too far", where=(4.5, -1.0)))
    again = run.one(A.StartApproach)
    assert (again.mode, again.avoid) == ("mapped", ((4.5, -1.0),))


def test_not_held_after_the_retries_searches_again_from_the_last_sighting_a_bounded_number_of_times():
    run = Run({"max_researches": 1})
    run.accept()
    run.feed(I.NavResult(run.seq, True, None, "reached", estimate=(5.0, -1.0)))
    assert run.one(A.StartGrasp).target == "banana"
    run.feed(I.ManipProgress(run.seq, "look", 1))
    run.feed(I.ManipResult(run.seq, "not_held", "not_held", "attempt 1..3 empty"))
    assert run.state.phase is Phase.SEARCH and run.one(A.StartApproach).near == (5.0, -1.0)
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    run.feed(I.ManipResult(run.seq, "not_held", "uncertain", "could not tell"))
    out = run.state.outcome
    assert (out.cause, out.detail) == (MissionCause.NOT_HELD, "uncertain")
    assert "2 grasp jobs and 1 re-search" in out.reason


def test_a_regrasp_inside_the_grasp_job_goes_back_to_plan_grasp_and_is_recorded():
    run = Run()
    run.accept()
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    for phase in ("look", "plan", "pre_grasp", "descend", "close", "lift", "carry", "verify_fingers",
                  "reopen", "retreat"):
        run.feed(I.ManipProgress(run.seq, phase, 1))
    assert run.state.phase is Phase.VERIFY_GRASP
    run.feed(I.ManipProgress(run.seq, "look", 2))
    assert run.state.phase is Phase.PLAN_GRASP
    assert run.of(A.Recovery)[0].kind == "regrasp" and run.state.regrasps == 1


@pytest.mark.parametrize("cause,expected", [("too_wide", MissionCause.UNGRASPABLE),
                                            ("too_narrow", MissionCause.UNGRASPABLE),
                                            ("error", MissionCause.ERROR)])
def test_grasp_failures_that_a_new_search_cannot_fix_end_the_mission(cause, expected):
    run = Run()
    run.accept()
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    run.feed(I.ManipResult(run.seq, "failed", cause, "because"))
    assert run.state.outcome.cause is expected and run.state.outcome.detail == cause


# -- pause, resume, cancel ---------------------------------------------------------------------
def test_an_estop_pauses_and_only_resume_after_the_reset_goes_on():
    run = Run()
    run.accept()
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    run.feed(I.ManipProgress(run.seq, "descend", 1))
    old = run.seq
    run.feed(I.EStop("button"))
    assert run.state.paused and run.of(A.StopAll) and run.state.phase is Phase.GRASP
    # what the e-stop's stop hooks produce is void
    assert run.feed(I.ManipResult(old, "failed", "estop", "e-stop: button")) == []
    assert run.feed(I.Tick(), dt=10_000.0) == []           # no timeout while paused
    assert run.feed(I.ReleaseRequest()) == []
    run.feed(I.Resume())
    assert run.one(A.Say).text.startswith("The e-stop is still latched") and run.state.paused
    run.feed(I.EStopReset())
    assert run.state.paused and not run.state.estop_latched
    run.feed(I.Resume())
    grasp = run.one(A.StartGrasp)
    assert grasp.seq == old + 1 and not run.state.paused and run.state.phase is Phase.PLAN_GRASP
    assert run.feed(I.ManipResult(old, "held", None, "late")) == []     # stale
    run.feed(I.ManipResult(run.seq, "held", None, "verified"))
    assert run.state.phase is Phase.RETURN


def test_an_estop_reported_by_the_grasp_before_the_estop_input_pauses_just_the_same():
    run = Run()
    run.accept()
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    run.feed(I.ManipResult(run.seq, "failed", "estop", "e-stop: button"))
    assert run.state.paused and run.state.estop_latched and run.state.phase is Phase.PLAN_GRASP
    assert run.feed(I.EStop("button")) == []                   # already paused: nothing new to do
    run.feed(I.Resume())
    assert not run.of(A.StartGrasp)


def test_a_job_cancelled_by_someone_else_pauses_and_resumes_without_a_reset():
    run = Run()
    run.accept()
    run.feed(I.NavResult(run.seq, False, "cancelled", "stop request"))
    assert run.state.paused and not run.state.estop_latched
    run.feed(I.Resume())
    assert run.one(A.StartApproach).seq == 2


def test_an_estop_in_listen_holds_the_command_until_resume():
    run = Run()
    run.feed(I.EStop())
    acts = run.accept()
    assert run.state.phase is Phase.SEARCH and not [a for a in acts if A.is_motion(a)]
    run.feed(I.EStopReset())
    run.feed(I.Resume())
    assert run.one(A.StartApproach).target == "banana"


def test_cancel_keeps_the_object_by_default():
    run = Run()
    run.accept()
    run.grasp_to_held()
    run.feed(I.Cancel("changed my mind"))
    out = run.state.outcome
    assert (run.state.phase, out.result, out.cause) == (Phase.CANCELLED, Result.CANCELLED, MissionCause.CANCELLED)
    assert "changed my mind" in out.reason and "still holding" in out.reason
    assert run.of(A.StopAll) and not run.of(A.Release)


def test_cancel_releases_the_object_when_configured_after_the_stop():
    run = Run({"cancel_object": "release"})
    run.accept()
    run.grasp_to_held()
    acts = run.feed(I.Cancel())
    kinds = [type(a) for a in acts]
    assert kinds.index(A.StopAll) < kinds.index(A.Release)
    assert "released" in run.state.outcome.reason


def test_cancel_does_not_release_while_the_estop_is_latched():
    run = Run({"cancel_object": "release"})
    run.accept()
    run.grasp_to_held()
    run.feed(I.EStop())
    run.feed(I.Cancel())
    assert not run.of(A.Release) and "e-stop is latched" in run.state.outcome.reason


# -- timeouts -----------------------------------------------------------------------------------
def test_a_phase_past_its_timeout_fails_with_cause_timeout_naming_the_phase():
    run = Run({"search_timeout": 50.0})
    run.accept()
    assert run.feed(I.Tick(), dt=50.0) == []
    run.feed(I.Tick(), dt=0.5)
    out = run.state.outcome
    assert (out.cause, out.phase, out.detail) == (MissionCause.TIMEOUT, "SEARCH", "SEARCH")
    assert "mission.search_timeout = 50 s" in out.reason and run.of(A.StopAll)


def test_a_recovery_restarts_the_phase_timer():
    run = Run({"search_timeout": 50.0})
    run.accept()
    run.feed(I.NavResult(run.seq, False, "not_found", "explored"), dt=45.0)
    run.feed(I.Tick(), dt=45.0)
    assert not run.state.terminal
    run.feed(I.Tick(), dt=6.0)
    assert run.state.outcome.cause is MissionCause.TIMEOUT


def test_listen_times_out_and_a_refused_command_fails_refused():
    run = Run({"listen_timeout": 10.0})
    run.feed(I.Tick(), dt=11.0)
    assert run.state.outcome.phase == "LISTEN" and run.state.outcome.cause is MissionCause.TIMEOUT
    other = Run()
    other.feed(I.CommandRefused("empty transcript"))
    assert other.state.outcome.cause is MissionCause.REFUSED and "empty transcript" in other.state.outcome.reason


def test_an_effect_that_cannot_start_fails_refused():
    run = Run()
    run.accept()
    run.feed(I.EffectRefused(run.seq, "navigation: no perception"))
    assert run.state.outcome.cause is MissionCause.REFUSED


# -- what is ignored ----------------------------------------------------------------------------
def test_stale_and_misrouted_inputs_are_ignored():
    run = Run()
    run.accept()
    before = run.state
    assert run.feed(I.NavResult(run.seq + 5, True, None, "someone else's")) == []
    assert run.feed(I.ManipResult(run.seq, "held", None, "not a grasp we started")) == []
    assert run.feed(I.ManipProgress(run.seq, "plan", 1)) == []
    assert run.feed(I.CommandAccepted(command(), HOME)) == []
    assert run.state == before


def test_terminal_states_absorb_everything():
    run = Run()
    run.feed(I.Cancel())
    done = run.state
    for inp in (I.Resume(), I.EStop(), I.Tick(), I.CommandAccepted(command(), HOME), I.Cancel(),
                I.NavResult(done.seq, True)):
        assert run.feed(inp, dt=10_000.0) == [] and run.state is done


def test_a_non_input_is_a_type_error_that_says_what_inputs_are():
    state, _ = M.start(1, {}, 0.0)
    with pytest.raises(TypeError, match="fetchd.mission.inputs"):
        M.step(state, "go", 1.0)


# -- inputs validate themselves ------------------------------------------------------------------
@pytest.mark.parametrize("make,match", [
    (lambda: I.NavResult(1, True, "not_found"), "cause exactly when it failed"),
    (lambda: I.NavResult(1, False, "lost", "x"), "unknown navigation cause 'lost'"),
    (lambda: I.ManipResult(1, "held", "not_held"), "has no cause"),
    (lambda: I.ManipResult(1, "failed"), "needs a cause"),
    (lambda: I.ManipResult(1, "dropped", "error"), "unknown manipulation result 'dropped'"),
    (lambda: I.ManipProgress(-1, "look"), "seq -1"),
    (lambda: I.NavResult(1, True, None, "", estimate=(float("nan"), 0.0)), "finite"),
    (lambda: I.CommandAccepted(command(), HOME, "lidar"), "'mapped' or 'vision'"),
    (lambda: I.Destination("tag"), "tag id"),
    (lambda: I.Destination("person"), "person's name"),
    (lambda: I.Destination("kitchen"), "home, person, tag"),
    (lambda: I.MissionCommand("person:bob", I.Destination("home")), "object class"),
    (lambda: I.MissionCommand.from_mapping({"object": "cup"}), "destination"),
])
def test_bad_inputs_are_refused_with_what_is_allowed(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_a_command_round_trips_through_the_parsers_json_shape():
    for d in ({"action": "bring", "object": "cup", "destination": {"kind": "home"}},
              {"action": "take", "object": "bottle", "destination": {"kind": "person", "name": "Alice"}},
              {"action": "put", "object": "cup", "destination": {"kind": "tag", "id": 3, "name": "banana bin"}}):
        assert I.MissionCommand.from_mapping(d).to_dict() == d
    assert command("cup", "tag", tag_id=3).describe() == "the cup to tag 3"


def test_the_parsers_command_converts_through_its_to_dict():
    from fetchd.mission.command import Command, Destination

    cmd = I.MissionCommand.from_mapping(Command.fetch("banana", Destination.tag(2, "banana bin")))
    assert (cmd.object, cmd.destination.kind, cmd.destination.tag_id) == ("banana", "tag", 2)
    assert cmd.describe() == "the banana to the banana bin"
    home = I.MissionCommand.from_mapping(Command.fetch("cup"))
    assert home.destination.kind == "home" and home.describe() == "the cup back here"


@pytest.mark.parametrize("cause", ["timeout", "blocked", "joint_limit", "not_held"])
def test_grasp_failures_about_where_the_robot_stood_search_again(cause):
    """A base reposition that timed out, an arm stopped short or at a joint limit: a fresh approach
    (another standpoint) may do better, so the mission searches again, bounded by max_researches."""
    run = Run()
    run.accept()
    run.feed(I.NavResult(run.seq, True, None, "reached"))
    run.feed(I.ManipResult(run.seq, "failed" if cause != "not_held" else "not_held", cause, "because"))
    assert run.state.phase.value == "SEARCH" and run.state.researches == 1
