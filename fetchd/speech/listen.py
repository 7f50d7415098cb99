"""LISTEN as one call: audio or text in, a validated command (or the reason there is none) out.

The socket's ``listen {seconds? | wav?}`` and ``command {text}``, ``fetchctl
listen --wav`` and ``fetchd demo --say/--wav`` all do the same four steps —
get audio, transcribe, parse, validate — and must refuse the same way, so the
steps live here once. :class:`Listener` is built at start-up (the recogniser
loads its grammar then, not on the first command) from the ``[speech]``
section and the robot's :class:`~fetchd.mission.vocabulary.Vocabulary`, and
is rebuilt when the vocabulary changes (a face enrolled, a tag destination
configured).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from .. import settings
from ..mission.command import Command, ParseError
from ..mission.parser import CommandParser, RuleParser
from ..mission.vocabulary import Vocabulary
from .audio import Audio, Microphone, read_wav
from .backend import SpeechToText, Transcript, make_backend
from .endpoint import EndpointSettings


def make_parser(cfg: Mapping[str, Any], vocab: Vocabulary, name: str | None = None) -> CommandParser:
    """The parser ``speech.parser`` (or ``name``) names: ``rules`` (offline) or ``gemini``."""
    s = settings.section(cfg, "speech")
    name = name or s.parser
    if name == "gemini":
        from ..mission.gemini import GeminiParser
        return GeminiParser.from_config(cfg, vocab)
    if name == "rules":
        return RuleParser(vocab, s.min_confidence)
    raise ValueError(f"unknown parser {name!r}; parsers: rules, gemini")


@dataclass(frozen=True)
class Heard:
    """One LISTEN: the ``transcript`` (None for typed text), and either the ``command`` or the ``error``."""

    transcript: Transcript | None
    command: Command | None = None
    error: ParseError | None = None

    @property
    def text(self) -> str:
        return self.transcript.text if self.transcript is not None else (self.error.transcript if self.error else "")

    def to_dict(self) -> dict[str, Any]:
        return {"transcript": self.transcript.to_dict() if self.transcript else None,
                "command": self.command.to_dict() if self.command else None,
                "error": self.error.to_dict() if self.error else None}


class Listener:
    """Recogniser, parser and microphone for one vocabulary; one LISTEN at a time."""

    def __init__(self, cfg: Mapping[str, Any], vocab: Vocabulary, *, backend: SpeechToText | None = None,
                 parser: CommandParser | None = None, microphone: Microphone | None = None) -> None:
        self.settings = settings.section(cfg, "speech")
        self.vocab = vocab
        self._cfg = cfg
        self._backend = backend
        self.parser = parser or make_parser(cfg, vocab)
        self._mic = microphone
        self.endpoint = EndpointSettings.from_config(cfg) if self.settings.endpointing else None

    @property
    def backend(self) -> SpeechToText:
        """The recogniser, made on first use unless given (text-only callers never load one)."""
        if self._backend is None:
            self._backend = make_backend(self._cfg, self.vocab)
        return self._backend

    def text(self, text: str) -> Heard:
        """A typed command, parsed and validated."""
        try:
            return Heard(None, self.parser.parse(text))
        except ParseError as exc:
            return Heard(None, error=exc)

    def audio(self, audio: Audio) -> Heard:
        transcript = self.backend.transcribe(audio)
        try:
            return Heard(transcript, self.parser.parse(transcript.text, transcript.confidence))
        except ParseError as exc:
            return Heard(transcript, error=exc)

    def wav(self, path: str | Path) -> Heard:
        return self.audio(read_wav(path))

    def microphone(self, seconds: float | None = None) -> Heard:
        """Record (until silence when end-pointing is on, at most ``seconds``) and hear it."""
        if self._mic is None:
            s = self.settings
            self._mic = Microphone(s.device or None, s.sample_rate, s.frame_ms)
        return self.audio(self._mic.record(seconds or self.settings.record_seconds, self.endpoint))

    def close(self) -> None:
        if self._backend is not None:
            self._backend.close()
