"""Face recognition at full rate only while somebody is looking for a person.

Why: locating and encoding faces is the dearest thing perception does (dlib's
HOG over an upsampled frame plus a ResNet encoding: 0.3–0.9 s per 320×240
frame on this project's two loaded cores, measured in home-1), and on a
lockstep simulator every frame's work is sim time standing still. A fetch
spends most of its time searching for an object and carrying it, when no face
matters; run at ``faces.rate_hz`` all along, recognition made a whole home-1
fetch two to three times slower in wall time. So the recogniser runs on every
frame its own rate limit lets through only while ``wanted()`` says a person is
being looked for (a mission's person search, a navigator approach to
``person:NAME``), and otherwise on one frame per :data:`IDLE_PERIOD` of frame
time, so ``status`` and the ``detection`` events still see who is about.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

#: seconds of frame time between recognitions while nobody is looking for a person
IDLE_PERIOD = 2.0


class FacesOnDemand:
    """Wraps a recogniser (:class:`~.faces.FaceRecogniser` or
    :class:`~.face_watch.LazyFaceRecogniser`) for the perception worker: the same
    ``process(frame, people)`` and ``known``, gated by ``wanted()``."""

    def __init__(self, inner: Any, wanted: Callable[[], bool], idle_period: float = IDLE_PERIOD) -> None:
        if not (isinstance(idle_period, (int, float)) and idle_period > 0):
            raise ValueError(f"idle_period must be a positive number of seconds, got {idle_period!r}")
        self.inner = inner
        self.wanted = wanted
        self.idle_period = float(idle_period)
        self._next_idle = -math.inf
        self.skipped = 0          # frames not recognised because nobody was looking for a person

    @property
    def known(self):
        return self.inner.known

    def process(self, frame, people: Sequence = ()):
        """The inner recogniser's ``process`` if a person is wanted, or the idle period has
        passed; None (a skipped frame, as the rate limit's) otherwise."""
        if not self.wanted():
            if frame.stamp < self._next_idle:
                self.skipped += 1
                return None
            self._next_idle = frame.stamp + self.idle_period
        return self.inner.process(frame, people)

    def __getattr__(self, name: str):
        # everything else (reload, stores, counters) is the inner recogniser's
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)
