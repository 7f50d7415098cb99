"""Energy-based end-pointing: when did the speaker start, and when did they stop?

Why: a fixed 5 s recording makes a person wait out the clock after "bring me
the banana" (1.5 s of speech), and hands the recogniser seconds of room noise
it can mistake for words. The end-pointer follows the frame energy (dBFS)
against a noise floor it learns from the quiet before speech: speech starts
after ``min_speech`` seconds of frames ``start_db`` above the floor, and ends
after ``end_silence`` seconds of frames less than ``stop_db`` above it. A
hysteresis (start above stop) keeps one loud breath from ending an utterance.

It is pure and sample-counted — no clock — so tests feed it synthetic audio
and a microphone feeds it blocks as they arrive; the result is the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np


@dataclass(frozen=True)
class EndpointSettings:
    """The end-pointer's thresholds (the ``[speech]`` section's keys of the same names)."""

    frame_ms: int = 30
    start_db: float = 10.0
    stop_db: float = 6.0
    min_level_db: float = -50.0
    min_speech: float = 0.15
    end_silence: float = 0.8
    pre_roll: float = 0.3

    def __post_init__(self) -> None:
        if self.stop_db > self.start_db:
            raise ValueError(f"stop_db ({self.stop_db}) must not exceed start_db ({self.start_db}): "
                             "speech must get quieter to end than it got loud to start")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "EndpointSettings":
        from .. import settings
        s = settings.section(cfg, "speech")
        return cls(frame_ms=s.frame_ms, start_db=s.start_db, stop_db=s.stop_db, min_level_db=s.min_level_db,
                   min_speech=s.min_speech, end_silence=s.end_silence, pre_roll=s.pre_roll)


def level_db(frame: np.ndarray) -> float:
    """RMS level of int16 samples in dB relative to full scale (-120 for digital silence)."""
    if len(frame) == 0:
        return -120.0
    rms = math.sqrt(float(np.mean(np.square(frame.astype(np.float64))))) / 32768.0
    return 20.0 * math.log10(rms) if rms > 1e-6 else -120.0


class Endpointer:
    """Feed it int16 blocks; :meth:`feed` turns True once an utterance has ended.

    ``state`` is ``waiting`` (no speech yet), ``speech`` or ``done``;
    ``start``/``end`` are sample indices of the utterance once known.
    """

    def __init__(self, settings: EndpointSettings | None = None, rate: int = 16000) -> None:
        self.s = settings or EndpointSettings()
        self.rate = int(rate)
        self.frame = max(1, int(self.rate * self.s.frame_ms / 1000))
        self._pending = np.zeros(0, np.int16)
        self._pos = 0                      # samples already framed
        self.floor: float | None = None
        self.state = "waiting"
        self.start: int | None = None
        self.end: int | None = None
        self._run = 0                      # consecutive frames of the kind that changes state
        self._run_start = 0

    def feed(self, block: np.ndarray) -> bool:
        if self.state == "done":
            return True
        self._pending = np.concatenate([self._pending, np.asarray(block, dtype=np.int16)])
        while len(self._pending) >= self.frame and self.state != "done":
            frame, self._pending = self._pending[:self.frame], self._pending[self.frame:]
            self._frame(level_db(frame))
            self._pos += self.frame
        return self.state == "done"

    def _frame(self, db: float) -> None:
        if self.floor is None:
            self.floor = db
        need = math.ceil(self.s.min_speech * 1000 / self.s.frame_ms) or 1
        if self.state == "waiting":
            if db >= max(self.floor + self.s.start_db, self.s.min_level_db):
                if self._run == 0:
                    self._run_start = self._pos
                self._run += 1
                if self._run >= need:
                    self.state, self.start, self._run = "speech", self._run_start, 0
            else:
                self._run = 0
                # the floor follows the quiet: falls at once, rises slowly (a fan starting)
                self.floor = db if db < self.floor else 0.95 * self.floor + 0.05 * db
            return
        quiet = db < max(self.floor + self.s.stop_db, self.s.min_level_db)
        if quiet:
            if self._run == 0:
                self._run_start = self._pos
            self._run += 1
            if self._run * self.s.frame_ms / 1000.0 >= self.s.end_silence:
                self.state, self.end = "done", self._run_start
        else:
            self._run = 0

    def trim(self, samples: np.ndarray) -> np.ndarray:
        """``samples`` (everything fed) cut to the utterance with pre-roll; all of it if no speech was found."""
        if self.start is None:
            return samples
        a = max(0, self.start - int(self.s.pre_roll * self.rate))
        # 0.3 s past the last loud frame keeps a word's quiet ending ("-s", "-t")
        b = len(samples) if self.end is None else min(len(samples), self.end + int(0.3 * self.rate))
        return samples[a:b]
