"""The runner's watch on the carried object: a drop on the way is noticed on the next tick."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

from fetchd.manipulation.outcome import ObjectLost
from fetchd.mission import inputs as I
from fetchd.mission.effects import Effects
from fetchd.mission.phases import Phase
from fetchd.mission.runner import MissionRunner

from .machine_helpers import Run, command


class _Manipulator:
    def __init__(self, lost: str | None) -> None:
        self.lost = lost

    def ensure_still_held(self, what):
        if self.lost:
            raise ObjectLost(f"{what}: {self.lost}")


def _effects(lost):
    e = Effects.__new__(Effects)          # only the manipulator and the pose are used by the check
    e.manipulator = _Manipulator(lost)
    e.robot = SimpleNamespace(pose=SimpleNamespace(x=2.5, y=-1.0, theta=0.3))
    return e


def _runner_in_return(lost):
    run = Run()
    run.accept(command("banana", "home"))
    run.grasp_to_held()
    assert run.state.phase is Phase.RETURN and run.state.holding
    fed = []
    return SimpleNamespace(state=run.state, effects=_effects(lost), _step=fed.append), fed


def test_the_fingers_gap_tells_the_effects_whether_the_object_is_still_held():
    assert _effects(None).object_lost() is None
    assert "closed on nothing" in _effects("the fingers closed on nothing").object_lost()


def test_a_drop_on_the_way_is_fed_to_the_machine_and_a_held_object_is_not():
    runner, fed = _runner_in_return("the fingers closed to 30 mm")
    MissionRunner._watch_held(runner)
    assert len(fed) == 1 and isinstance(fed[0], I.ObjectLost) and "30 mm" in fed[0].reason
    assert fed[0].where == (2.5, -1.0)          # where the robot was: the object lies near
    runner, fed = _runner_in_return(None)
    MissionRunner._watch_held(runner)
    assert fed == []


def test_the_watch_asks_nothing_outside_the_trip_or_while_paused():
    runner, fed = _runner_in_return("gone")
    runner.state = dataclasses.replace(runner.state, paused=True)
    MissionRunner._watch_held(runner)
    runner.state = dataclasses.replace(runner.state, paused=False, phase=Phase.DELIVER)
    MissionRunner._watch_held(runner)
    assert fed == []
