"""LISTEN in one call: text, a WAV file and the microphone all end in a command or a coded refusal."""

from __future__ import annotations

import numpy as np
import pytest

from fetchd import config
from fetchd.mission.command import Command, Destination, ErrorCode
from fetchd.mission.parser import RuleParser
from fetchd.mission.vocabulary import GRASPABLE_COCO, TagBin, Vocabulary
from fetchd.speech.audio import Audio, write_wav
from fetchd.speech.backend import SpeechToText, Transcript
from fetchd.speech.listen import Listener, make_parser

VOCAB = Vocabulary(objects=GRASPABLE_COCO, people=("alice",), bins=(TagBin(2, "banana bin"),))
CFG = config.defaults()


class Scripted(SpeechToText):
    """A recogniser that 'hears' the given texts in turn, recording the audio it was handed."""

    name = "scripted"

    def __init__(self, *heard):
        self.heard, self.audio = list(heard), []

    def transcribe(self, audio):
        self.audio.append(audio)
        text, conf = self.heard.pop(0)
        return Transcript(text, conf, self.name, 0.01, audio.seconds)


def test_text_is_parsed_without_loading_a_recogniser():
    lst = Listener(CFG, VOCAB)
    h = lst.text("take the mug to alice")
    assert h.command == Command.fetch("cup", Destination.person("alice")) and h.error is None
    assert lst._backend is None
    bad = lst.text("bring the chair")
    assert bad.command is None and bad.error.code is ErrorCode.NOT_GRASPABLE
    assert bad.to_dict()["error"]["code"] == "NOT_GRASPABLE" and bad.text == "bring the chair"


def test_wav_goes_through_the_recogniser_and_confidence_counts(tmp_path):
    rec = Scripted(("put the apple in the banana bin", None), ("bring me the banana", 0.2))
    lst = Listener(CFG, VOCAB, backend=rec)
    write_wav(tmp_path / "a.wav", Audio(np.zeros(8000, np.int16)))
    h = lst.wav(tmp_path / "a.wav")
    assert h.command == Command.fetch("apple", Destination.tag(2, "banana bin"))
    assert h.to_dict()["transcript"]["text"] == "put the apple in the banana bin"
    low = lst.wav(tmp_path / "a.wav")
    assert low.error.code is ErrorCode.LOW_CONFIDENCE and low.text == "bring me the banana"
    assert rec.audio[0].seconds == pytest.approx(0.5)


def test_microphone_records_then_hears():
    class Mic:
        def __init__(self):
            self.calls = []

        def record(self, seconds, endpoint):
            self.calls.append((seconds, endpoint))
            return Audio(np.zeros(1600, np.int16))
    mic = Mic()
    lst = Listener(CFG, VOCAB, backend=Scripted(("fetch the orange", None)), microphone=mic)
    assert lst.microphone().command == Command.fetch("orange")
    assert mic.calls[0][0] == 5.0 and mic.calls[0][1] is not None      # record_seconds, end-pointing on


def test_parser_choice():
    assert isinstance(make_parser(CFG, VOCAB), RuleParser)
    with pytest.raises(ValueError, match="rules, gemini"):
        make_parser(CFG, VOCAB, "regex")
