"""The person search's decisions against a recording navigator: bodies seen become look-outs,
a look that ends without the face moves on, and only the result the mission must hear passes."""

from __future__ import annotations

import math

import pytest

from fetchd.drivers.types import Pose2D
from fetchd.mission.person_search import LOOK_DISTANCE, LOOK_TURNS, PersonSearch
from fetchd.navigation.lookout import BLOCKED, FREE

TARGET = "person:astronaut"


class RecordingNavigator:
    """The navigator's requests as (kind, args); ``phase`` is what ``status()`` reports."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.phase = "scan"
        #: spots (x, y) -> score; every spot is open floor unless ``blocked`` says otherwise
        self.blocked = lambda x, y: False

    def lookout_scores(self, spots, towards):
        return [BLOCKED if self.blocked(x, y) else FREE for x, y in spots]

    def approach(self, target, mode):
        self.calls.append(("approach", target, mode))

    def goto(self, x, y):
        self.calls.append(("goto", round(x, 3), round(y, 3)))

    def status(self):
        last = next((c for c in reversed(self.calls)), None)
        kind = last[0] if last else None
        return {"job": None if kind is None else {"job": kind, "phase": self.phase}}


class World:
    def __init__(self) -> None:
        self.nav = RecordingNavigator()
        self.pose = Pose2D(0.0, 0.0, 0.0)
        self.face = False

    def search(self) -> PersonSearch:
        return PersonSearch(self.nav, lambda: self.pose, TARGET, "mapped", lambda: self.face)


def body(x, y, confirmed=True, cls="person"):
    return {"class": cls, "world": [x, y, 0.4], "confirmed": confirmed}


def result(job, reached, cause=None):
    return {"job": job, "result": "reached" if reached else "failed", "cause": cause, "reason": "r"}


def test_with_nobody_seen_it_explores_for_the_face():
    w = World()
    s = w.search()
    s.start()
    assert w.nav.calls == [("approach", TARGET, "mapped")] and s.state == "explore"


def test_a_body_seen_while_exploring_sends_the_robot_to_a_look_out_on_its_side():
    w = World()
    s = w.search()
    s.start()
    s.on_detection(body(4.0, 0.0, confirmed=False))           # not confirmed yet: nothing
    assert len(w.nav.calls) == 1
    s.on_detection(body(4.0, 0.0))
    assert w.nav.calls[-1] == ("goto", round(4.0 - LOOK_DISTANCE, 3), 0.0) and s.state == "goto"
    # reached: the approach starts there, with its scan at face height
    assert s.on_result(result("goto", True)) is None
    assert w.nav.calls[-1] == ("approach", TARGET, "mapped") and s.state == "look"


def test_bodies_seen_before_the_search_are_looked_at_first():
    w = World()
    s = w.search()
    s.start([{"class": "person", "world": [0.0, 3.0, 0.3], "confirmed": True},
             {"class": "cup", "world": [1.0, 1.0, 0.4], "confirmed": True}])
    assert w.nav.calls == [("goto", 0.0, round(3.0 - LOOK_DISTANCE, 3))]


def test_a_look_without_the_face_tries_the_other_sides_then_explores_on():
    w = World()
    s = w.search()
    s.start([body(4.0, 0.0)])
    gotos = []
    for _ in LOOK_TURNS:
        gotos.append(w.nav.calls[-1])
        s.on_result(result("goto", True))
        w.nav.phase = "scan"
        s.on_progress()                       # still scanning: the look goes on
        assert s.state == "look"
        w.nav.phase = "explore"
        s.on_progress()                       # the scan is over, no face: the next side
    spots = [(g[1], g[2]) for g in gotos]
    assert all(math.isclose(math.hypot(x - 4.0, y), LOOK_DISTANCE, abs_tol=1e-3) for x, y in spots)
    assert len(set(spots)) == len(LOOK_TURNS)
    # every side looked at: the running approach explores on, with no new request
    assert s.state == "explore" and w.nav.calls[-1][0] == "approach"
    n = len(w.nav.calls)
    s.on_detection(body(4.2, 0.1))            # the same body again: nothing new to do
    assert len(w.nav.calls) == n


def test_a_look_out_in_a_wall_stands_on_the_open_floor_nearest_it():
    """The ideal spot 1.5 m before the body is in a wall's margin (x < 2.7): the look goes to
    the nearest open spot on that side (1.3 m out on the same bearing), not into the wall."""
    w = World()
    w.nav.blocked = lambda x, y: x < 2.7
    s = w.search()
    s.start([body(4.0, 0.0)])
    assert w.nav.calls[-1] == ("goto", round(4.0 - 1.3, 3), 0.0)


def _every_look(w, s) -> list[tuple]:
    """Reach each look-out in turn with no face there; the gotos the search made."""
    gotos = []
    while s.state == "goto":
        gotos.append(w.nav.calls[-1])
        s.on_result(result("goto", True))
        w.nav.phase = "explore"
        s.on_progress()
    return gotos


def test_a_side_with_no_spot_to_stand_on_is_skipped_without_driving():
    """A body against a wall (x > 4.2 blocked): the sides behind it are skipped at once; every
    goto goes to open floor, and the looks still go round the body."""
    w = World()
    w.nav.blocked = lambda x, y: x > 4.2
    s = w.search()
    s.start([body(4.0, 0.0)])
    gotos = _every_look(w, s)
    assert all(g[0] == "goto" and g[1] <= 4.2 for g in gotos)
    bearings = sorted(round(math.degrees(math.atan2(g[2], g[1] - 4.0))) for g in gotos)
    # the robot's side, 60° either way of it, and the sides 60° off the wall shifted 25° off it
    assert bearings == [-120, -85, 85, 120, 180]
    assert s.bodies[0].looks == len(LOOK_TURNS) and sum("skipped" in n for n in s.notes) == 1
    assert s.state == "explore"


def test_the_face_recognised_on_the_way_to_a_look_out_closes_in_at_once():
    w = World()
    s = w.search()
    s.start([body(4.0, 0.0)])
    w.face = True
    s.on_detection({"class": TARGET, "world": [4.1, 0.0, 1.6], "confirmed": True})
    assert w.nav.calls[-1] == ("approach", TARGET, "mapped") and s.state == "close"
    assert s.on_result(result("goto", False, "replaced")) is None        # the goto's end: stale
    final = result("approach", True)
    assert s.on_result(final) is final


def test_the_sides_of_one_body_are_looked_from_before_the_next_body():
    w = World()
    s = w.search()
    s.start([body(4.0, 0.0)])
    s.on_result(result("goto", True))
    w.pose = Pose2D(2.5, 0.0, 0.0)
    s.on_detection(body(1.5, 0.0))            # nearer than the body being looked at
    w.nav.phase = "explore"
    s.on_progress()
    _, x, y = w.nav.calls[-1]
    assert math.isclose(math.hypot(x - 4.0, y), LOOK_DISTANCE, abs_tol=1e-3)
    assert [b.looks for b in s.bodies] == [2, 0]


def test_a_body_placed_at_the_robot_is_an_occluder_not_a_person():
    w = World()
    s = w.search()
    s.start()
    w.pose = Pose2D(3.0, 1.0, 0.0)
    s.on_detection(body(3.2, 1.1))
    assert s.bodies == [] and s.state == "explore"


def test_somebody_else_s_face_rules_their_body_out():
    w = World()
    s = w.search()
    s.start([body(4.0, 0.0), body(0.0, 6.0)])
    assert w.nav.calls[-1] == ("goto", round(4.0 - LOOK_DISTANCE, 3), 0.0)      # the nearer first
    s.on_result(result("goto", True))
    s.on_detection({"class": "person:grace_hopper", "world": [3.9, 0.1, 1.6], "confirmed": True})
    s.on_detection({"class": "person:unknown", "world": [0.0, 6.0, 1.6], "confirmed": True})
    w.nav.phase = "explore"
    s.on_progress()
    assert s.bodies[0].ruled_out == "grace_hopper" and not s.bodies[1].ruled_out
    assert w.nav.calls[-1] == ("goto", 0.0, round(6.0 - LOOK_DISTANCE, 3))


def test_an_unreachable_look_out_moves_on_and_the_search_failure_is_the_mission_s():
    w = World()
    s = w.search()
    s.start([body(4.0, 0.0)])
    for _ in LOOK_TURNS:
        assert s.on_result(result("goto", False, "unreachable")) is None
    assert w.nav.calls[-1] == ("approach", TARGET, "mapped") and s.state == "explore"
    failed = result("approach", False, "not_found")
    assert s.on_result(failed) is failed


def test_the_navigator_s_vision_fallback_waits_while_bodies_are_left_to_look_at():
    w = World()
    s = w.search()
    s.start()
    assert s.on_fallback() is True                  # nobody seen: the mission hears of it
    s._add(2.0, 2.0)                                # a body seen while a look was under way
    assert s.on_fallback() is False and w.nav.calls[-1][0] == "goto"


@pytest.mark.parametrize("cause", ["cancelled", "rejected"])
def test_a_stop_by_someone_else_is_the_mission_s_to_handle(cause):
    w = World()
    s = w.search()
    s.start([body(4.0, 0.0)])
    ev = result("goto", False, cause)
    assert s.on_result(ev) is ev


def test_results_of_the_search_s_own_replaced_jobs_are_dropped():
    w = World()
    s = w.search()
    s.start()
    assert s.on_result(result("goto", True)) is None         # no goto is running: stale
    s.replacing = True
    assert s.on_result(result("approach", False, "replaced")) is None


def test_a_person_search_needs_a_person_target():
    with pytest.raises(ValueError, match="person:NAME"):
        PersonSearch(RecordingNavigator(), lambda: Pose2D(0, 0, 0), "banana", "mapped", lambda: False)


def test_a_look_beside_a_side_with_no_spot_shifts_towards_it():
    """The side 60° round from the far one (absolute bearing -60° from the body) has no spot
    anywhere: its neighbours shift 25° towards it, so a face turned that way is within 30° of
    one of them (random world 12: the astronaut facing a wall was missed by 40°)."""
    w = World()

    def blocked(x, y):
        a = math.degrees(math.atan2(y, x - 4.0))
        return -88.0 <= a <= -32.0
    w.nav.blocked = blocked
    s = w.search()
    s.start([body(4.0, 0.0)])
    gotos = _every_look(w, s)
    bearings = [round(math.degrees(math.atan2(g[2], g[1] - 4.0))) for g in gotos]
    assert bearings == [180, -95, -25, 60, 120], bearings
