"""Faces on demand: every frame while a person is wanted, one per idle period otherwise."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from fetchd.perception.face_demand import FacesOnDemand


class CountingRecogniser:
    def __init__(self) -> None:
        self.stamps: list[float] = []
        self.known = SimpleNamespace(people=["astronaut"], names=["astronaut"])
        self.reloads = 3

    def process(self, frame, people=()):
        self.stamps.append(frame.stamp)
        return []


def frames(t0, t1, dt=0.2):
    n = round((t1 - t0) / dt)
    return [SimpleNamespace(stamp=round(t0 + i * dt, 6)) for i in range(n)]


def test_frames_pass_while_wanted_and_one_per_idle_period_otherwise():
    inner = CountingRecogniser()
    wanted = {"on": False}
    faces = FacesOnDemand(inner, lambda: wanted["on"], idle_period=2.0)
    for f in frames(0.0, 5.0):
        faces.process(f)
    assert inner.stamps == [0.0, 2.0, 4.0]
    wanted["on"] = True
    for f in frames(5.0, 6.0):
        assert faces.process(f) == []
    assert inner.stamps[3:] == [5.0, 5.2, 5.4, 5.6, 5.8]
    assert faces.skipped == 22


def test_it_shows_the_inner_recogniser_s_face_set_and_attributes():
    inner = CountingRecogniser()
    faces = FacesOnDemand(inner, lambda: False)
    assert faces.known.people == ["astronaut"] and faces.reloads == 3
    with pytest.raises(AttributeError):
        faces.no_such_thing


def test_a_non_positive_idle_period_is_refused():
    with pytest.raises(ValueError, match="idle_period"):
        FacesOnDemand(CountingRecogniser(), lambda: False, idle_period=0)
