"""The Google Speech backend against a local stub of the v2 endpoint (same HTTP shape, no network)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fetchd import config
from fetchd.mission.vocabulary import GRASPABLE_COCO, Vocabulary
from fetchd.speech.audio import Audio
from fetchd.speech.backend import make_backend
from fetchd.speech.errors import RecognitionFailed
from fetchd.speech.google import GoogleBackend

from .stub_http import stub_server

AUDIO = Audio((np.sin(np.arange(16000) / 5.0) * 8000).astype(np.int16))


def google_reply(transcript, confidence=0.93):
    lines = [{"result": []}]
    if transcript is not None:
        lines.append({"result": [{"alternative": [{"transcript": transcript, "confidence": confidence},
                                                  {"transcript": "bring me a banana"}], "final": True}],
                      "result_index": 0})
    return lambda req: (200, "application/json", "\n".join(json.dumps(x) for x in lines).encode())


def test_transcribes_through_the_endpoint():
    with stub_server(google_reply("bring me the banana")) as (url, seen):
        t = GoogleBackend(key="k123", language="en-GB", endpoint=url + "/speech-api/v2/recognize").transcribe(AUDIO)
    assert (t.text, t.confidence, t.backend) == ("bring me the banana", 0.93, "google")
    assert t.audio_seconds == pytest.approx(1.0)
    req = seen[0]
    assert req["method"] == "POST" and req["path"] == "/speech-api/v2/recognize"
    assert req["query"]["key"] == ["k123"] and req["query"]["lang"] == ["en-GB"]
    assert req["headers"]["Content-Type"] == "audio/x-flac; rate=16000"
    assert req["body"][:4] == b"fLaC"


def test_nothing_heard_is_an_empty_transcript():
    with stub_server(google_reply(None)) as (url, _):
        t = GoogleBackend(endpoint=url).transcribe(AUDIO)
    assert t.text == "" and t.confidence is None


def test_an_error_reply_is_recognition_failed():
    with stub_server(lambda req: (403, "text/plain", b"forbidden")) as (url, _):
        with pytest.raises(RecognitionFailed, match="Google Speech"):
            GoogleBackend(endpoint=url).transcribe(AUDIO)
    with stub_server(lambda req: (200, "text/html", b"<html>captive portal</html>")) as (url, _):
        with pytest.raises(RecognitionFailed, match="no usable answer"):
            GoogleBackend(endpoint=url).transcribe(AUDIO)


def test_factory_reads_key_from_the_environment(monkeypatch):
    monkeypatch.setenv("MY_SPEECH_KEY", "from-env")
    with stub_server(google_reply("fetch the cup", 0.4)) as (url, seen):
        cfg = config.merge(config.defaults(), {"speech": {"backend": "google", "google_endpoint": url,
                                                          "google_key_env": "MY_SPEECH_KEY"}})
        backend = make_backend(cfg, Vocabulary(objects=GRASPABLE_COCO))
        t = backend.transcribe(AUDIO)
    assert isinstance(backend, GoogleBackend)
    assert seen[0]["query"]["key"] == ["from-env"]
    assert (t.text, t.confidence) == ("fetch the cup", 0.4)
