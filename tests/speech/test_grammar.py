"""The JSGF grammar made from the vocabulary: what it holds, what it drops, and that the parser reads it all."""

from __future__ import annotations

import random

import pytest

from fetchd.mission.command import ParseError
from fetchd.mission.parser import RuleParser
from fetchd.mission.vocabulary import GRASPABLE_COCO, TagBin, Vocabulary
from fetchd.speech.grammar import build_grammar

from .jsgf import rules, sentence

VOCAB = Vocabulary(objects=GRASPABLE_COCO, people=("Alice", "Bob", "astronaut"),
                   bins=(TagBin(2, "banana bin"), TagBin(33, "toy box")))


def test_grammar_holds_what_the_robot_knows():
    g = build_grammar(VOCAB)
    r = rules(g.text)
    assert g.text.startswith("#JSGF V1.0;")
    for word in ("banana", "sports", "mug", "alice", "astronaut", "toy", "box", "marker", "twenty",
                 "thirty", "bring", "give", "home"):
        assert word in g.words, word
    assert "thirty three" in r["number"] and "twenty one" not in r["number"]   # 0-20 and the bins' ids
    assert "chair" not in g.words                                              # not graspable
    assert "person" in r and "bin" in r


def test_phrases_with_unknown_words_are_dropped_and_reported():
    g = build_grammar(Vocabulary(objects=GRASPABLE_COCO, people=("alice", "zxqv")),
                      known=lambda w: w != "zxqv")
    assert g.dropped == ("zxqv",)
    assert "zxqv" not in g.text and "alice" in g.text


def test_no_people_and_no_bins_leave_those_rules_out():
    g = build_grammar(Vocabulary(objects=("banana",)))
    r = rules(g.text)
    assert "person" not in r and "bin" not in r and "<person>" not in g.text
    with pytest.raises(ValueError, match="empty"):
        build_grammar(Vocabulary(objects=()))


def test_every_sentence_the_grammar_allows_parses():
    """What the recogniser can hear, the parser can read (seeded sample of the grammar's sentences)."""
    p = RuleParser(VOCAB)
    text = build_grammar(VOCAB).text
    rng = random.Random(3)
    failures = []
    for _ in range(400):
        s = sentence(text, rng)
        try:
            p.parse(s)
        except ParseError as exc:
            failures.append((s, exc.code.value, str(exc)))
    assert not failures, failures[:5]
