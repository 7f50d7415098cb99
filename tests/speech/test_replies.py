"""Spoken replies: the texts, and a speaker that never blocks its caller."""

from __future__ import annotations

import threading

import pytest

from fetchd import config
from fetchd.mission.command import Command, Destination, ErrorCode, ParseError
from fetchd.speech.replies import Speaker, confirmation, outcome, refusal


class Recorder:
    """A TTS stand-in: records each argv; optionally holds the first call until released."""

    def __init__(self, hold=False):
        self.calls, self.hold = [], hold
        self.release, self.started = threading.Event(), threading.Event()
        self.done = threading.Condition()

    def __call__(self, argv):
        self.started.set()
        if self.hold:
            assert self.release.wait(10)
        with self.done:
            self.calls.append(argv)
            self.done.notify_all()

    def wait_for(self, n):
        with self.done:
            assert self.done.wait_for(lambda: len(self.calls) >= n, timeout=10)


def test_reply_texts():
    assert confirmation(Command.fetch("banana", Destination.person("Alice"))) == "Bringing the banana to Alice"
    assert confirmation(Command.fetch("cup", Destination.tag(2, "banana bin"))) == "Putting the cup in the banana bin"
    assert confirmation(Command.fetch("cup", Destination.tag(4))) == "Putting the cup at tag 4"
    assert confirmation(Command.fetch("cup")) == "Bringing the cup back here"
    cup = Command.fetch("cup")
    assert outcome(cup, "not_found") == "I could not find a cup"
    assert outcome(cup, "done") == "Here is the cup"
    assert outcome(Command.fetch("cup", Destination.person("Bob")), "done") == "I brought the cup to Bob"
    assert outcome(cup, "failed", "the grasp slipped") == "I could not fetch the cup: the grasp slipped"
    assert refusal(ParseError(ErrorCode.NOT_GRASPABLE, "I cannot pick up a chair; I can fetch: banana")) == \
        "I cannot pick up a chair"
    assert "say it again" in refusal(ParseError(ErrorCode.LOW_CONFIDENCE, "x"))


def test_say_returns_before_the_tts_finishes():
    rec = Recorder(hold=True)
    sp = Speaker("espeak-ng -v en-us", runner=rec)
    assert sp.say("Bringing the banana to Alice")        # returns although the TTS is held
    assert rec.started.wait(10) and rec.calls == []
    rec.release.set()
    rec.wait_for(1)
    assert rec.calls == [["espeak-ng", "-v", "en-us", "Bringing the banana to Alice"]]
    sp.close()
    sp.close()                                           # idempotent
    assert not sp.say("after close")


def test_a_full_queue_drops_the_oldest_waiting_reply():
    rec = Recorder(hold=True)
    sp = Speaker("tts", runner=rec, max_queue=2)
    sp.say("one")
    assert rec.started.wait(10)                          # "one" is being spoken
    for text in ("two", "three", "four"):
        sp.say(text)
    assert sp.dropped == 1
    rec.release.set()
    rec.wait_for(3)
    assert [c[-1] for c in rec.calls] == ["one", "three", "four"]
    sp.close()


def test_text_is_made_safe_for_argv():
    rec = Recorder()
    sp = Speaker(["tts"], runner=rec)
    sp.say("--help me\x07   now")
    rec.wait_for(1)
    assert rec.calls[0] == ["tts", "help me\\x07 now"]
    sp.close()


def test_a_failing_tts_loses_only_the_reply():
    calls = []

    def broken(argv):
        calls.append(argv)
        if len(calls) == 1:
            raise OSError("audio device busy")
    done = threading.Event()
    sp = Speaker("tts", runner=lambda argv: (broken(argv), done.set() if len(calls) == 2 else None))
    sp.say("first")
    sp.say("second")
    assert done.wait(10)
    assert sp.spoken == 1
    sp.close()


def test_disabled_when_off_or_missing():
    assert not Speaker("no-such-tts-program-xyz").enabled
    assert not Speaker("espeak-ng", enabled=False).say("hello")
    assert not Speaker("").enabled
    cfg = config.merge(config.defaults(), {"speech": {"replies": False}})
    assert not Speaker.from_config(cfg).enabled
