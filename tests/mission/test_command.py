"""The command schema: its JSON shape, round trips, and validation against what the robot knows."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, strategies as st

from fetchd import config
from fetchd.errors import FetchdError
from fetchd.mission.command import Command, Destination, DestinationKind, ErrorCode, ParseError
from fetchd.mission.vocabulary import GRASPABLE_COCO, TagBin, Vocabulary
from fetchd.targets import Target

VOCAB = Vocabulary(objects=GRASPABLE_COCO, people=("Alice", "Bob"), bins=(TagBin(2, "banana bin"),))


def test_json_shape_is_the_issues():
    c = Command.fetch("banana", Destination.person("alice"))
    assert c.to_dict() == {"action": "fetch", "object": "banana",
                           "destination": {"kind": "person", "name": "alice"}}
    assert Command.fetch("cup").to_dict()["destination"] == {"kind": "home"}
    assert Command.fetch("cup", Destination.tag(3)).to_dict()["destination"] == {"kind": "tag", "id": 3}


destinations = st.one_of(
    st.just(Destination.home()),
    st.builds(Destination.person, st.sampled_from(["alice", "Bob", "mary jane"])),
    st.builds(Destination.tag, st.integers(0, 586), st.one_of(st.none(), st.just("banana bin"))))


@given(st.sampled_from(GRASPABLE_COCO), destinations)
def test_round_trips_through_json(obj, dest):
    c = Command.fetch(obj, dest)
    assert Command.from_dict(json.loads(json.dumps(c.to_dict()))) == c
    assert hash(c) == hash(Command.from_dict(c.to_dict()))


@pytest.mark.parametrize("data, code", [
    ("banana", ErrorCode.BAD_COMMAND),
    ({"object": "banana"}, ErrorCode.BAD_COMMAND),
    ({"object": "banana", "destination": {"kind": "home"}, "extra": 1}, ErrorCode.BAD_COMMAND),
    ({"action": "dance", "object": "banana", "destination": {"kind": "home"}}, ErrorCode.BAD_COMMAND),
    ({"object": "", "destination": {"kind": "home"}}, ErrorCode.NO_OBJECT),
    ({"object": "banana", "destination": {"kind": "garage"}}, ErrorCode.BAD_COMMAND),
    ({"object": "banana", "destination": {"kind": "home", "name": "x"}}, ErrorCode.BAD_COMMAND),
    ({"object": "banana", "destination": {"kind": "person"}}, ErrorCode.BAD_COMMAND),
    ({"object": "banana", "destination": {"kind": "tag", "id": -1}}, ErrorCode.BAD_TAG),
    ({"object": "banana", "destination": {"kind": "tag", "id": True}}, ErrorCode.BAD_TAG),
    ({"object": "banana", "destination": {"kind": "tag", "id": "2"}}, ErrorCode.BAD_TAG),
    ({"object": "banana", "destination": "alice"}, ErrorCode.BAD_COMMAND),
])
def test_bad_shapes_are_refused_with_what_is_allowed(data, code):
    with pytest.raises(ParseError) as err:
        Command.from_dict(data)
    assert err.value.code is code
    assert isinstance(err.value, FetchdError)
    assert str(err.value)


def test_validate_uses_the_vocabularys_spelling():
    c = Command.fetch("Mug", Destination.person("ALICE")).validate(VOCAB)
    assert c == Command.fetch("cup", Destination.person("Alice"))
    # a bin's name given as a person (fetchctl --to "banana bin") becomes its tag
    assert Command.fetch("apple", Destination.person("banana bin")).validate(VOCAB).destination == \
        Destination.tag(2, "banana bin")
    # a tag with a name gets it; a numbered tag with no bin stays nameless
    assert Command.fetch("apple", Destination.tag(2)).validate(VOCAB).destination.name == "banana bin"
    assert Command.fetch("apple", Destination.tag(7)).validate(VOCAB).destination == Destination.tag(7)


@pytest.mark.parametrize("command, code, says", [
    (Command.fetch("chair"), ErrorCode.NOT_GRASPABLE, "banana"),
    (Command.fetch("spaceship"), ErrorCode.NO_OBJECT, "I can fetch"),
    (Command.fetch("cup", Destination.person("zed")), ErrorCode.UNKNOWN_PERSON, "Alice, Bob"),
    (Command.fetch("cup", Destination.tag(587)), ErrorCode.BAD_TAG, "0 to 586"),
    (Command.fetch("cup", Destination.tag(3, "banana bin")), ErrorCode.UNKNOWN_BIN, "tag 2"),
    (Command.fetch("cup", Destination.tag(2, "red bin")), ErrorCode.UNKNOWN_BIN, "banana bin"),
])
def test_validation_refuses_what_the_robot_cannot_do(command, code, says):
    with pytest.raises(ParseError) as err:
        command.validate(VOCAB)
    assert err.value.code is code
    assert says in str(err.value)


def test_destination_from_fetchctl_text():
    assert Destination.from_text("me") == Destination.home()
    assert Destination.from_text("") == Destination.home()
    assert Destination.from_text("tag:4") == Destination.tag(4)
    assert Destination.from_text("person:alice") == Destination.person("alice")
    assert Destination.from_text("Alice") == Destination.person("Alice")
    with pytest.raises(ParseError) as err:
        Destination.from_text("tag:x")
    assert err.value.code is ErrorCode.BAD_TAG


def test_targets_for_the_search():
    c = Command.fetch("banana", Destination.tag(2))
    assert c.object_target() == Target.object_class("banana")
    assert c.destination.target() == Target.tag(2)
    assert Destination.person("alice").target() == Target.person("alice")
    assert Destination.home().target() is None
    assert Destination.home().kind is DestinationKind.HOME


def test_vocabulary_from_config_reads_tags_and_faces():
    cfg = config.merge(config.defaults(), {"tags": {"destinations": [{"id": 2, "name": "banana bin"}],
                                                    "family": "tag16h5"}})
    v = Vocabulary.from_config(cfg, face_names=["bob", "alice", "bob"])
    assert v.people == ("alice", "bob")
    assert v.bins == (TagBin(2, "banana bin"),)
    assert v.tag_limit == 30
    assert "banana" in v.objects and "chair" not in v.objects and "chair" in v.classes
    # a detector with other classes: only its graspable ones
    v2 = Vocabulary.from_config(cfg, class_names=["banana", "chair", "widget"])
    assert v2.objects == ("banana",)
    assert v2.object_class("mug") is None        # no cup class: the synonym goes too


def test_parse_error_carries_code_and_transcript():
    e = ParseError("NO_OBJECT", "nothing", "bring it")
    assert e.code is ErrorCode.NO_OBJECT
    assert e.to_dict() == {"code": "NO_OBJECT", "message": "nothing", "transcript": "bring it"}
    with pytest.raises(ValueError):
        ParseError("NOT_A_CODE", "x")
