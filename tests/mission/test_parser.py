"""The offline rule parser: phrasings people use, the issue's errors, and generated commands round-tripping."""

from __future__ import annotations

import pytest
from hypothesis import given, settings, strategies as st

from fetchd.mission.command import Command, Destination, ErrorCode, ParseError
from fetchd.mission.parser import RuleParser, tokens
from fetchd.mission.vocabulary import GRASPABLE_COCO, TagBin, Vocabulary, read_number, spell_number

VOCAB = Vocabulary(objects=GRASPABLE_COCO, people=("Alice", "Bob", "astronaut", "Mary Jane"),
                   bins=(TagBin(2, "banana bin"), TagBin(5, "recycling"), TagBin(3, "toy box")))
P = RuleParser(VOCAB)
HOME = Destination.home()


def person(n):
    return Destination.person(n)


def tag(i, name=None):
    return Destination.tag(i, name)


@pytest.mark.parametrize("text, obj, dest", [
    # the and the brief's examples
    ("bring me the banana", "banana", HOME),
    ("take the bottle to Alice", "bottle", person("Alice")),
    ("put the cup in the banana bin", "cup", tag(2, "banana bin")),
    ("could you grab me the apple please", "apple", HOME),
    ("take the mug to bob", "cup", person("Bob")),
    ("put the ball in bin two", "sports ball", tag(2, "banana bin")),
    ("drop the bottle into the banana bin", "bottle", tag(2, "banana bin")),
    ("give alice the remote", "remote", person("Alice")),
    # every verb
    ("fetch the orange", "orange", HOME), ("get me the carrot", "carrot", HOME),
    ("carry the donut back", "donut", HOME), ("deliver the mouse to bob", "mouse", person("Bob")),
    ("hand the scissors to the astronaut", "scissors", person("astronaut")),
    ("pick up the toothbrush and bring it home", "toothbrush", HOME),
    ("place the bowl on tag five", "bowl", tag(5, "recycling")),
    # destinations
    ("bring the phone to tag two", "cell phone", tag(2, "banana bin")),
    ("put the teddy on marker 3", "teddy bear", tag(3, "toy box")),
    ("drop the apple at tag:7", "apple", tag(7)),
    ("put the apple on april tag twelve", "apple", tag(12)),
    ("put the donut in bin number four", "donut", tag(4)),
    ("put the donut in the recycling", "donut", tag(5, "recycling")),
    ("put the hot dog in the toy box", "hot dog", tag(3, "toy box")),
    ("bring the cup back here", "cup", HOME),
    ("get the remote control for bob", "remote", person("Bob")),
    ("bring the apple to mary jane", "apple", person("Mary Jane")),
    ("bring Mary Jane the apple", "apple", person("Mary Jane")),
    ("bring the remote to bob's room", "remote", person("Bob")),
    # homophones: to / too / two
    ("bring the apple too alice", "apple", person("Alice")),
    ("bring the apple two alice", "apple", person("Alice")),
    ("put the apple on tag to", "apple", tag(2, "banana bin")),
    ("put the apple on tag too", "apple", tag(2, "banana bin")),
    ("put the apple on marker for", "apple", tag(4)),
    # synonyms, plurals, the teddy before the animal, fillers and punctuation
    ("Bring me the BANANAS!", "banana", HOME),
    ("bring me a tennis ball", "sports ball", HOME),
    ("bring the bear", "teddy bear", HOME),
    ("hey robot, could you please fetch my phone now? thanks", "cell phone", HOME),
    ("bring two bananas", "banana", HOME),
    ("bring the cup from the chair", "cup", HOME),
    ("look for the apple", "apple", HOME),
])
def test_phrasings(text, obj, dest):
    assert P.parse(text) == Command.fetch(obj, dest)


@pytest.mark.parametrize("text, code, says", [
    ("", ErrorCode.EMPTY_TRANSCRIPT, "bring me the banana"),
    ("   ", ErrorCode.EMPTY_TRANSCRIPT, "heard nothing"),
    ("bring it to me", ErrorCode.NO_OBJECT, "I can fetch: banana"),
    ("what time is it", ErrorCode.NO_OBJECT, "banana"),
    ("bring the banana and the apple", ErrorCode.AMBIGUOUS_OBJECT, "banana, apple"),
    ("bring the chair", ErrorCode.NOT_GRASPABLE, "cannot pick up a chair"),
    ("bring the person", ErrorCode.NOT_GRASPABLE, "person"),
    ("bring the banana to zed", ErrorCode.UNKNOWN_PERSON, "Alice, Bob"),
    ("give zed the remote", ErrorCode.UNKNOWN_PERSON, "zed"),
    ("put the cup in the red bin", ErrorCode.UNKNOWN_BIN, "banana bin (tag 2)"),
    ("put the cup in the bin", ErrorCode.UNKNOWN_BIN, "which bin"),
    ("take the mug to the kitchen", ErrorCode.UNKNOWN_BIN, "kitchen"),
    ("put the apple into the sink", ErrorCode.UNKNOWN_BIN, "sink"),
    ("put the apple on tag 900", ErrorCode.BAD_TAG, "0 to 586"),
    ("put the apple on the tag", ErrorCode.BAD_TAG, "tag two"),
    ("bring the banana to", ErrorCode.LOW_CONFIDENCE, "where"),
    ("bring the banana to alice and put it in tag 3", ErrorCode.AMBIGUOUS_DESTINATION, "Alice"),
])
def test_errors_say_what_was_wrong_and_what_is_allowed(text, code, says):
    with pytest.raises(ParseError) as err:
        P.parse(text)
    assert err.value.code is code, str(err.value)
    assert says in str(err.value)
    assert err.value.transcript == " ".join(text.split())


def test_one_bin_makes_the_bin_unambiguous():
    one = RuleParser(Vocabulary(objects=GRASPABLE_COCO, bins=(TagBin(2, "banana bin"),)))
    assert one.parse("put the cup in the bin").destination == tag(2, "banana bin")


def test_low_confidence_is_refused_before_parsing():
    with pytest.raises(ParseError) as err:
        P.parse("bring me the banana", confidence=0.3)
    assert err.value.code is ErrorCode.LOW_CONFIDENCE and "0.30" in str(err.value)
    assert P.parse("bring me the banana", confidence=0.9).object == "banana"
    assert RuleParser(VOCAB, min_confidence=0.0).parse("bring me the banana", confidence=0.0)
    with pytest.raises(ValueError):
        RuleParser(VOCAB, min_confidence=2.0)


def test_no_people_enrolled_says_how_to_enrol():
    lonely = RuleParser(Vocabulary(objects=GRASPABLE_COCO))
    with pytest.raises(ParseError) as err:
        lonely.parse("take the cup to alice")
    assert err.value.code is ErrorCode.UNKNOWN_PERSON and "fetchctl faces add" in str(err.value)


def test_tokens_and_numbers():
    assert tokens("Tag:2, please!") == ["tag", "2", "please"]
    assert tokens("bob's mug") == ["bob", "mug"]
    for n in (0, 7, 13, 20, 42, 100, 105, 586, 999):
        words = spell_number(n).split()
        assert read_number(words, 0) == (n, len(words))
    assert read_number(["two", "five"], 0) == (25, 2)
    assert read_number(["to"], 0) == (2, 1)
    assert read_number(["to"], 0, homophones=False) is None
    assert read_number(["hundred"], 0) is None
    with pytest.raises(ValueError):
        spell_number(1000)


# -- generated commands: any valid command, said any of the ways people say it, parses back --------

SAID = {"cup": ["cup", "mug"], "sports ball": ["ball", "sports ball", "tennis ball"],
        "cell phone": ["phone", "cell phone"], "teddy bear": ["teddy", "teddy bear"],
        "remote": ["remote", "remote control"], "donut": ["donut", "doughnut"]}


@st.composite
def spoken(draw):
    obj = draw(st.sampled_from(GRASPABLE_COCO))
    said = draw(st.sampled_from(SAID.get(obj, [obj])))
    art = draw(st.sampled_from(["the", "a", "my"]))
    kind = draw(st.sampled_from(["home", "person", "bin", "tag"]))
    pre = draw(st.sampled_from(["", "please ", "could you ", "hey robot can you "]))
    post = draw(st.sampled_from(["", " please", " now", " thanks"]))
    verb = draw(st.sampled_from(["bring", "fetch", "get", "grab", "take", "carry", "deliver", "hand", "give"]))
    if kind == "home":
        form = draw(st.sampled_from(["{v} me {a} {o}", "{v} {a} {o} back", "{v} {a} {o} to me",
                                     "{v} {a} {o} home", "{v} {a} {o} here", "{v} {a} {o}"]))
        text, dest = form.format(v=verb, a=art, o=said), HOME
    elif kind == "person":
        who = draw(st.sampled_from(VOCAB.people))
        spoken_who = draw(st.sampled_from([who, who.lower(), who.upper()]))
        form = draw(st.sampled_from(["{v} {a} {o} to {p}", "{v} {p} {a} {o}", "{v} {a} {o} for {p}",
                                     "{v} {a} {o} too {p}", "{v} {a} {o} over to {p}"]))
        text, dest = form.format(v=verb, a=art, o=said, p=spoken_who), person(who)
    elif kind == "bin":
        b = draw(st.sampled_from(VOCAB.bins))
        verb = draw(st.sampled_from(["put", "drop", "place", verb]))
        prep = draw(st.sampled_from(["in", "into", "to"]))
        text, dest = f"{verb} {art} {said} {prep} the {b.name}", tag(b.id, b.name)
    else:
        n = draw(st.integers(0, VOCAB.tag_limit - 1))
        word = draw(st.sampled_from(["tag", "marker", "april tag"]))
        num = draw(st.sampled_from([str(n), spell_number(n)]))
        prep = draw(st.sampled_from(["on", "at", "to", "in"]))
        verb = draw(st.sampled_from(["put", "drop", verb]))
        b = VOCAB.bin_with_id(n)
        text, dest = f"{verb} {art} {said} {prep} {word} {num}", tag(n, b.name if b else None)
    return pre + text + post, Command.fetch(obj, dest)


@settings(max_examples=300, deadline=None)
@given(spoken())
def test_any_valid_command_round_trips_through_text(case):
    text, expected = case
    assert P.parse(text) == expected, text


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=60))
def test_arbitrary_text_parses_or_is_refused_with_a_code(text):
    try:
        c = P.parse(text)
    except ParseError as exc:
        assert exc.code in ErrorCode and str(exc)
    else:
        assert c.validate(VOCAB) == c      # whatever it accepts is already valid


@settings(max_examples=100, deadline=None)
@given(spoken())
def test_describe_reads_back_as_the_same_command(case):
    _, expected = case
    assert P.parse(expected.describe()) == expected
