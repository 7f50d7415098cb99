"""The speech-to-text interface, and the factory that picks a backend from config.

One small interface — :meth:`SpeechToText.transcribe` from 16 kHz mono audio
to a :class:`Transcript` — so the LISTEN phase, ``fetchctl listen`` and the
benchmark never care whether the words came from pocketsphinx on the robot or
Google online. A backend that cannot run (its package or model missing) is a
:class:`~.errors.BackendUnavailable` naming what to install, raised when it is
made, not on the first command.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping

from .errors import BackendUnavailable

if TYPE_CHECKING:
    from ..mission.vocabulary import Vocabulary
    from .audio import Audio

BACKENDS = ("pocketsphinx", "google")


@dataclass(frozen=True)
class Transcript:
    """What a recogniser heard: ``text`` ("" for nothing), its ``confidence`` (None if it gives none),
    the ``backend`` name, ``seconds`` spent decoding and the ``audio_seconds`` decoded."""

    text: str
    confidence: float | None
    backend: str
    seconds: float = 0.0
    audio_seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"text": self.text, "confidence": self.confidence, "backend": self.backend,
                "seconds": round(self.seconds, 4), "audio_seconds": round(self.audio_seconds, 3)}


class SpeechToText(ABC):
    """A recogniser: audio in, words out. Not required to be thread-safe (LISTEN runs one at a time)."""

    name: str = ""

    @abstractmethod
    def transcribe(self, audio: "Audio") -> Transcript:
        """The words in ``audio`` (16 kHz mono int16); an empty text when it heard none."""

    def close(self) -> None:
        """Release what the backend holds (idempotent)."""


def make_backend(cfg: Mapping[str, Any], vocab: "Vocabulary", name: str | None = None) -> SpeechToText:
    """The backend ``speech.backend`` (or ``name``) names, built for ``vocab``."""
    from .. import settings
    s = settings.section(cfg, "speech")
    name = name or s.backend
    if name == "pocketsphinx":
        from .endpoint import EndpointSettings
        from .sphinx import SphinxBackend
        return SphinxBackend(vocab, model_dir=s.sphinx_model or None, dict_path=s.sphinx_dict or None,
                             max_tag_number=s.max_tag_number, endpoint=EndpointSettings.from_config(cfg))
    if name == "google":
        from .google import GoogleBackend
        return GoogleBackend.from_settings(s)
    raise BackendUnavailable(f"unknown speech backend {name!r}; backends: {', '.join(BACKENDS)}")
