"""Navigation targets: objects, tag bins and people are resolved before anything moves,
and each kind gets its own head tilt and standoff."""

from __future__ import annotations

import pytest

from fetchd import config as config_mod
from fetchd.daemon import rpc
from fetchd.daemon.methods import MethodTable
from fetchd.daemon.nav_methods import register_navigation
from fetchd.daemon.rpc import RpcError
from fetchd.navigation.target_kinds import FACE_TILT, LOW_TILT, kind_of
from fetchd.perception.tags import Destinations
from fetchd.perception.targets import UnavailableTargetError, resolve_target

OBJECTS = ("cup", "banana", "sports ball")


class _Tags:
    destinations = Destinations([{"id": 2, "name": "banana bin"}], "tag36h11")


class _Faces:
    class known:
        names = ["grace_hopper", "grace_hopper", "astronaut"]


class _Perception:
    tags, faces = _Tags(), _Faces()


class _Navigator:
    def __init__(self):
        self.calls = []

    def approach(self, target, mode):
        self.calls.append((target, mode))
        return {"job": "approach", "target": target}


def test_objects_tags_and_people_resolve_to_canonical_names():
    assert resolve_target("Bananas", OBJECTS) == "banana"
    assert resolve_target("tag:2", OBJECTS, tags=_Tags()) == "tag:2"
    assert resolve_target("tag 7", OBJECTS, tags=_Tags()) == "tag:7"
    assert resolve_target("person:Grace Hopper", OBJECTS, faces=_Faces()) == "person:grace_hopper"


@pytest.mark.parametrize("text, kw, words", [
    ("person:ada", {"faces": _Faces()}, ["no one of that name", "astronaut, grace_hopper", "faces add"]),
    ("person:ada", {}, ["face recognition is off"]),
    ("tag:2", {}, ["AprilTag detection is off"]),
])
def test_unavailable_people_and_tags_are_refused_with_the_reason(text, kw, words):
    with pytest.raises(UnavailableTargetError) as exc:
        resolve_target(text, OBJECTS, **kw)
    for w in words:
        assert w in str(exc.value)


def test_a_tag_id_the_family_cannot_hold_is_refused():
    with pytest.raises(Exception, match="ids 0–586"):
        resolve_target("tag:5000", OBJECTS, tags=_Tags())


def test_the_approach_method_rejects_bad_targets_and_never_starts_a_job():
    table, nav = MethodTable(), _Navigator()
    register_navigation(table, nav, lambda: OBJECTS, _Perception())
    for bad in ("person:ada", "tag:5000", "giraffe"):
        method, params = table.prepare("approach", {"target": bad})
        with pytest.raises(RpcError) as exc:
            table.call(method, params)
        assert exc.value.code == rpc.COMMAND_REJECTED, bad
    assert nav.calls == []
    method, params = table.prepare("approach", {"target": "person:astronaut", "mode": "vision"})
    table.call(method, params)
    method, params = table.prepare("approach", {"target": "tag:2"})
    table.call(method, params)
    assert nav.calls == [("person:astronaut", "vision"), ("tag:2", None)]


def test_each_kind_of_target_has_its_tilt_and_standoff():
    cfg = config_mod.load(overrides={"navigation": {"standoff": 0.35, "person_standoff": 0.9}})["navigation"]
    person, tag, obj = kind_of("person:astronaut", cfg), kind_of("tag:0", cfg), kind_of("cup", cfg)
    assert person.standoff == 0.9 and person.tilt == person.scan_tilt == FACE_TILT > 0
    assert person.near_tilt > person.tilt, "vision mode looks further up as a face comes near"
    assert person.drive_tilt == LOW_TILT and not person.seen_while_driving, \
        "mapped mode drives looking at the floor ahead, not at faces"
    assert tag.standoff == obj.standoff == 0.35 and obj.tilt == obj.scan_tilt == obj.drive_tilt == LOW_TILT < 0
    assert obj.near_tilt < obj.tilt and obj.seen_while_driving and tag.seen_while_driving
    assert kind_of(None, cfg).kind == "object"
