"""LISTEN's audio half: a recording or a WAV file to a transcript, with the grammar of the moment.

The offline recogniser decodes against a grammar built from what the robot can
do *now* — the detector's graspable classes, the people enrolled, the tag bins
— so the recogniser is rebuilt when that vocabulary changes (someone enrolled)
and kept otherwise (building it costs a tenth of a second). Recording blocks
for up to ``speech.record_seconds``; the socket method runs on a worker thread,
never the control loop's.
"""

from __future__ import annotations

import math
import threading
from pathlib import Path
from typing import Any, Mapping

from ..errors import CommandRejected


class Listener:
    """Hears a command: microphone or WAV in, :class:`~fetchd.speech.backend.Transcript` out."""

    def __init__(self, config: Mapping[str, Any]) -> None:
        self.config = config
        self._backend = None
        self._vocab_key = None
        self._lock = threading.Lock()      # one recording and decoder at a time

    def hear(self, vocab, seconds: float | None = None, wav: str | None = None):
        from ..speech.audio import Microphone, read_wav
        from ..speech.endpoint import EndpointSettings
        from ..speech.errors import SpeechError
        sec = self.config["speech"]
        if seconds is not None and not (isinstance(seconds, (int, float)) and math.isfinite(seconds)
                                        and 0.5 <= seconds <= 60):
            raise CommandRejected(f"listen seconds {seconds!r}: must be between 0.5 and 60")
        with self._lock:
            try:
                if wav is not None:
                    path = Path(wav)
                    if not path.is_file():
                        raise CommandRejected(f"no such WAV file: {wav}")
                    audio = read_wav(path)
                else:
                    mic = Microphone(sec["device"] or None, sec["sample_rate"], sec["frame_ms"])
                    audio = mic.record(seconds or sec["record_seconds"],
                                       EndpointSettings.from_config(self.config) if sec["endpointing"] else None)
                return self._recogniser(vocab).transcribe(audio)
            except SpeechError as exc:
                raise CommandRejected(f"listen failed: {exc}") from None

    def _recogniser(self, vocab):
        from ..speech.backend import make_backend
        key = (vocab.objects, vocab.people, tuple(vocab.bins))
        if self._backend is None or key != self._vocab_key:
            if self._backend is not None:
                self._backend.close()
            self._backend = make_backend(self.config, vocab)
            self._vocab_key = key
        return self._backend
