"""Face recognition that starts when somebody is enrolled, not before.

Importing face_recognition loads dlib and its models: seconds of start-up (ten
on a loaded two-core machine), every time the daemon starts, for a face set
that may be empty. With nobody enrolled the daemon therefore holds this
stand-in, which looks at the face sets' listings (no dlib) every
:data:`~.faces.WATCH_S` of frame time and builds the real
:class:`~.faces.FaceRecogniser` on the perception thread once a photo appears
(``fetchctl faces add`` into a running daemon). Until then it recognises
nobody, which is what an empty face set means.
"""

from __future__ import annotations

import logging
import math
from typing import Callable, Sequence

import numpy as np

from .face_store import FaceStore, KnownFaces

log = logging.getLogger(__name__)

#: seconds of frame time between looks at the face sets (as the recogniser's own watch)
WATCH_S = 2.0


class LazyFaceRecogniser:
    """:class:`~.faces.FaceRecogniser`'s face to the worker, built on the first enrolment."""

    def __init__(self, build: Callable[[], object], stores: Sequence[FaceStore]) -> None:
        self._build = build
        self._stores = tuple(stores)
        self._real = None
        self._next = -math.inf
        self.known = KnownFaces([], np.zeros((0, 128)))

    @property
    def started(self) -> bool:
        return self._real is not None

    def process(self, frame, people=()):
        if self._real is None:
            if frame.stamp < self._next:
                return None
            self._next = frame.stamp + WATCH_S
            if not any(photos for s in self._stores for photos in s.people().values()):
                return None
            log.info("face set no longer empty: starting face recognition")
            self._real = self._build()
        found = self._real.process(frame, people)
        self.known = self._real.known
        return found
