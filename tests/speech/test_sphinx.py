"""pocketsphinx with the generated grammar, on a handful of utterances synthesised at test time."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from fetchd import config
from fetchd.mission.command import Command, Destination, ErrorCode, ParseError
from fetchd.mission.parser import RuleParser
from fetchd.mission.vocabulary import GRASPABLE_COCO, TagBin, Vocabulary
from fetchd.speech.audio import Audio, read_wav
from fetchd.speech.backend import make_backend
from fetchd.speech.errors import SpeechError
from fetchd.speech.sphinx import SphinxBackend

VOCAB = Vocabulary(objects=GRASPABLE_COCO, people=("alice", "bob", "bobjo", "qxzvt"),
                   bins=(TagBin(2, "banana bin"),))


@pytest.fixture(scope="module")
def sphinx():
    b = SphinxBackend(VOCAB)
    yield b
    b.close()


def synth(tmp_path, engine, voice, text):
    if not shutil.which(engine):
        pytest.skip(f"{engine} is not installed")
    p = tmp_path / f"{engine}-{voice}.wav"
    cmd = ["flite", "-voice", voice, "-t", text, "-o", str(p)] if engine == "flite" else \
        ["espeak-ng", "-v", voice, "-w", str(p), text]
    subprocess.run(cmd, check=True, capture_output=True, timeout=30)
    a = read_wav(p)
    # as a 3 s recording: quiet room before and after
    rng = np.random.default_rng(0)
    room = rng.standard_normal(3 * 16000) * 30
    room[8000:8000 + len(a.samples)] += a.samples
    return Audio(np.clip(room, -32768, 32767).astype(np.int16))


@pytest.mark.parametrize("engine, voice, text, expected", [
    ("flite", "slt", "take the apple to bob", Command.fetch("apple", Destination.person("bob"))),
    ("flite", "rms", "put the orange in the banana bin", Command.fetch("orange", Destination.tag(2, "banana bin"))),
    ("espeak-ng", "en-us", "bring me the banana", Command.fetch("banana")),
])
def test_synthesised_commands_are_heard_and_parse(sphinx, tmp_path, engine, voice, text, expected):
    t = sphinx.transcribe(synth(tmp_path, engine, voice, text))
    assert t.backend == "pocketsphinx" and t.confidence is None
    assert t.audio_seconds == pytest.approx(3.0, abs=0.01)
    assert RuleParser(VOCAB).parse(t.text) == expected, t.text


def test_silence_is_heard_as_nothing(sphinx):
    t = sphinx.transcribe(Audio(np.zeros(16000, np.int16)))
    with pytest.raises(ParseError) as err:
        RuleParser(VOCAB).parse(t.text)
    assert err.value.code in (ErrorCode.EMPTY_TRANSCRIPT, ErrorCode.NO_OBJECT)


def test_names_outside_the_dictionary(sphinx):
    assert sphinx.unspeakable == ("qxzvt",)          # reported, left out
    assert "bobjo" in sphinx.grammar.words            # "bob" + "jo", added to the dictionary


def test_wrong_rate_and_closed_backend(sphinx):
    with pytest.raises(SpeechError, match="16 kHz"):
        sphinx.transcribe(Audio(np.zeros(100, np.int16), rate=8000))


def test_factory_builds_it_from_config():
    cfg = config.merge(config.defaults(), {"speech": {"max_tag_number": 5}})
    b = make_backend(cfg, Vocabulary(objects=("banana",)))
    assert isinstance(b, SphinxBackend)
    assert "six" not in b.grammar.words and "five" in b.grammar.words
    b.close()
    with pytest.raises(SpeechError, match="closed"):
        b.transcribe(Audio(np.zeros(100, np.int16)))
