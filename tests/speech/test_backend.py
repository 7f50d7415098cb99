"""The speech config section and the backend factory."""

from __future__ import annotations

import pytest

from fetchd import config, settings
from fetchd.errors import ConfigError
from fetchd.mission.vocabulary import Vocabulary
from fetchd.speech.backend import Transcript, make_backend
from fetchd.speech.errors import BackendUnavailable


def test_speech_section_defaults_and_checks():
    s = settings.section(config.defaults(), "speech")
    assert (s.backend, s.parser, s.record_seconds, s.endpointing, s.replies) == \
        ("pocketsphinx", "rules", 5.0, True, True)
    with pytest.raises(ConfigError, match="speech.backend"):
        config.merge(config.defaults(), {"speech": {"backend": "whisper"}})
    with pytest.raises(ConfigError, match="speech.record_seconds"):
        config.merge(config.defaults(), {"speech": {"record_seconds": 0}})


def test_unknown_backend_names_the_known_ones():
    with pytest.raises(BackendUnavailable, match="pocketsphinx, google"):
        make_backend(config.defaults(), Vocabulary(objects=("banana",)), name="whisper")


def test_transcript_as_json():
    t = Transcript("bring me the banana", None, "pocketsphinx", 0.123456, 2.5)
    assert t.to_dict() == {"text": "bring me the banana", "confidence": None, "backend": "pocketsphinx",
                           "seconds": 0.1235, "audio_seconds": 2.5}
