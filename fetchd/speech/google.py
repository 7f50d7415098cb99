"""Online speech-to-text: Google Speech (the reference design's), through ``speechrecognition``.

``recognize_google`` posts FLAC to the v2 endpoint and reads its line-per-result
JSON; the endpoint is configurable so tests point it at a local stub speaking
the same shape, and nothing in a test reaches the network. The key comes from
``speech.google_key``, else the environment variable ``speech.google_key_env``,
else the library's shared test key (which Google may revoke: set your own).
"""

from __future__ import annotations

import os
import time
from typing import TYPE_CHECKING, Any

from .backend import SpeechToText, Transcript
from .errors import BackendUnavailable, RecognitionFailed

if TYPE_CHECKING:
    from .audio import Audio


def _speech_recognition() -> Any:
    try:
        import speech_recognition
    except ImportError:
        raise BackendUnavailable("the google backend needs the SpeechRecognition package "
                                 "(pip install 'fetchd[online]')") from None
    return speech_recognition


class GoogleBackend(SpeechToText):
    """Google Speech v2 through ``speech_recognition.Recognizer.recognize_google``."""

    name = "google"

    def __init__(self, key: str | None = None, language: str = "en-US",
                 endpoint: str = "http://www.google.com/speech-api/v2/recognize", timeout: float = 10.0) -> None:
        self._sr = _speech_recognition()
        self.key = key or None
        self.language = language
        self.endpoint = endpoint
        self._recognizer = self._sr.Recognizer()
        self._recognizer.operation_timeout = timeout

    @classmethod
    def from_settings(cls, s: Any) -> "GoogleBackend":
        key = s.google_key or (os.environ.get(s.google_key_env, "") if s.google_key_env else "")
        return cls(key or None, s.language, s.google_endpoint, s.online_timeout)

    def transcribe(self, audio: "Audio") -> Transcript:
        sr = self._sr
        data = sr.AudioData(audio.raw(), audio.rate, 2)
        t0 = time.perf_counter()
        try:
            result = self._recognizer.recognize_google(data, key=self.key, language=self.language,
                                                       show_all=True, endpoint=self.endpoint)
        except sr.UnknownValueError:
            result = []
        except sr.RequestError as exc:
            raise RecognitionFailed(f"Google Speech at {self.endpoint} failed: {exc}") from None
        except (OSError, ValueError) as exc:   # a reply that is not the API's JSON, a socket timeout
            raise RecognitionFailed(f"Google Speech at {self.endpoint} gave no usable answer: {exc}") from None
        seconds = time.perf_counter() - t0
        text, confidence = "", None
        if isinstance(result, dict):
            alts = [a for a in result.get("alternative", []) if isinstance(a, dict) and "transcript" in a]
            if alts:
                text = " ".join(str(alts[0]["transcript"]).split())
                c = alts[0].get("confidence")
                confidence = float(c) if isinstance(c, (int, float)) else None
        return Transcript(text, confidence, self.name, seconds, audio.seconds)
