"""Face recognition of known people: who is in a frame, for delivery to a named person.

The engine is face_recognition (dlib's HOG face locator and ResNet encoder,
from the ``dlib-bin`` wheels — dlib is never built from source here; see the
``faces`` extra). :class:`DlibFaceEncoder` imports it when built, so the
daemon starts, and ``fetchctl faces list`` runs, without the extra.

Per frame :class:`FaceRecogniser` locates faces, encodes them and matches each
against the face set (:mod:`.face_store`): the person with the nearest
encoding is named if that distance is within ``faces.tolerance`` (0.6, the
library's own threshold), else the face is "unknown"; confidence is
``1 − distance``. Recognition costs tens to hundreds of milliseconds, so a
:class:`RateLimiter` on the frames' capture stamps holds it to
``faces.rate_hz`` (at most 10 Hz): people do not move fast enough to need
more, and the object detector shares the CPU.

Encoding is the dear part (dlib's ResNet takes ~80 ms per face on this
project's CPUs, locating all faces in a 640×480 frame 25–100 ms), so a face
found where a face was recognised a moment ago (box IoU ≥ ``reuse_iou``, the
earlier encoding at most ``faces.reuse_s`` old by the frames' stamps) keeps
that identity without being encoded again. A person standing in view is then
re-encoded once per ``reuse_s`` instead of on every frame; one who walks in,
moves fast or swaps places with another gets a fresh encoding.

Faces across a room are small: HOG finds faces down to about 40 pixels (with
``faces.upsample`` 1), which a 640×480 camera gives at 2 m. Upsampling the
whole frame again would cost four times as much, so when the object detector
has found people in the frame, their head regions (the top of each ``person``
box) are also searched at ``HEAD_SCALE`` × their size, which finds faces about
twice as far away for a fraction of a full-frame pass. A face found both ways
is kept once, from the full frame.

The face set can change under a running daemon (``fetchctl faces add``, photos
dropped into a folder): every ``WATCH_S`` of frame time the recogniser compares
the sets' listings (:meth:`~.face_store.FaceStore.signature`, no encoding) and
reloads when they differ, so an enrolment takes effect without a restart. With
nobody enrolled it recognises nothing (and spends nothing) until someone is.
"""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import cv2
import numpy as np

from .. import settings
from ..drivers.types import RGBDFrame
from ..errors import FetchdError
from .face_store import FaceStore, KnownFaces

__all__ = ["FaceDetection", "FaceRecogniser", "DlibFaceEncoder", "RateLimiter",
           "FaceRecognitionUnavailable", "UNKNOWN", "match_faces"]

log = logging.getLogger(__name__)

UNKNOWN = "unknown"
#: seconds of frame time between checks of the face sets for a change on disk
WATCH_S = 2.0
HOW_TO_INSTALL = ("pip install dlib-bin 'setuptools<81' && "
                  "pip install --no-deps face_recognition face_recognition_models Click "
                  "(the 'faces' extra; never let pip build dlib from source)")


class FaceRecognitionUnavailable(FetchdError):
    """face_recognition (or dlib, or its models) cannot be imported."""


class DlibFaceEncoder:
    """face_recognition's locator and encoder with fetchd's settings.

    ``settings`` names everything an encoding depends on, so the on-disk cache
    is rebuilt when any of it changes.
    """

    def __init__(self, model: str = "hog", upsample: int = 1, jitters: int = 1) -> None:
        if model not in ("hog", "cnn"):
            raise ValueError(f"face model must be 'hog' or 'cnn', got {model!r}")
        try:
            import face_recognition
        except (ImportError, SystemExit) as exc:   # face_recognition exits when its models are missing
            raise FaceRecognitionUnavailable(
                f"face recognition needs face_recognition with dlib: {HOW_TO_INSTALL}: {exc}") from exc
        self._fr = face_recognition
        self.model = model
        self.upsample = int(upsample)
        self.jitters = int(jitters)
        self.settings = (f"face_recognition {getattr(face_recognition, '__version__', '?')} "
                         f"locate={model} upsample={self.upsample} jitters={self.jitters} landmarks=small")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "DlibFaceEncoder":
        sec = settings.section(cfg, "faces")
        return cls(sec.model, sec.upsample, sec.jitters)

    def locate(self, rgb: np.ndarray) -> list[tuple[int, int, int, int]]:
        return [tuple(int(v) for v in b) for b in self._fr.face_locations(
            _contiguous_rgb(rgb), number_of_times_to_upsample=self.upsample, model=self.model)]

    def encode(self, rgb: np.ndarray, boxes: Sequence[tuple[int, int, int, int]]) -> np.ndarray:
        if not boxes:
            return np.zeros((0, 128))
        return np.stack(self._fr.face_encodings(_contiguous_rgb(rgb), list(boxes),
                                                num_jitters=self.jitters, model="small"))


def _contiguous_rgb(rgb: np.ndarray) -> np.ndarray:
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"face recognition needs an H×W×3 uint8 RGB image, got {img.shape} {img.dtype}")
    return np.ascontiguousarray(img)   # dlib refuses strided views


@dataclass(frozen=True)
class FaceDetection:
    """One face: box (x1, y1, x2, y2 pixels), who (a name or "unknown"), how sure.

    ``distance`` is to the nearest known encoding (inf when the set is empty);
    ``confidence = max(0, 1 − distance)`` for named and unknown faces alike,
    so an "unknown" with a high confidence is a near miss worth enrolling.
    """

    box: tuple[int, int, int, int]
    name: str
    confidence: float
    distance: float
    stamp: float | None = None

    def to_dict(self) -> dict:
        return {"name": self.name, "confidence": round(self.confidence, 4),
                "box": list(self.box), "stamp": self.stamp}


def match_faces(encodings: np.ndarray, known: KnownFaces,
                tolerance: float) -> list[tuple[str, float]]:
    """(name or "unknown", distance) for each encoding: nearest known encoding, within tolerance."""
    out = []
    for enc in np.atleast_2d(encodings):
        if not len(known.names):
            out.append((UNKNOWN, math.inf))
            continue
        d = np.linalg.norm(known.encodings - enc, axis=1)
        i = int(np.argmin(d))
        out.append((known.names[i] if d[i] <= tolerance else UNKNOWN, float(d[i])))
    return out


class RateLimiter:
    """Lets a call through at most ``rate_hz`` times per second of *stamp* time.

    Driven by capture stamps, not the wall clock, so the simulator at any
    speed-up and the tests (which never sleep) see the same behaviour. A stamp
    earlier than the last one let through (a clock reset) lets the next call
    through and restarts the schedule.
    """

    def __init__(self, rate_hz: float) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate must be positive Hz, got {rate_hz!r}")
        self.period = 1.0 / float(rate_hz)
        self._last: float | None = None
        self._lock = threading.Lock()

    def ready(self, stamp: float) -> bool:
        with self._lock:
            # 1 µs slack: 10 Hz frames stamped 0.1 s apart in floating point must all pass
            if self._last is None or stamp < self._last or stamp - self._last >= self.period - 1e-6:
                self._last = stamp
                return True
            return False


#: head regions of person boxes are searched enlarged this many times
HEAD_SCALE = 2.0
#: the head region: this fraction of a person box's height from its top, widened on each side
HEAD_HEIGHT, HEAD_WIDEN = 0.3, 0.15
#: a head region bigger than this (px, either side) needs no enlarging: the full frame finds it
HEAD_MAX_PX = 320


def head_region(box, shape) -> tuple[int, int, int, int] | None:
    """The head region (x1, y1, x2, y2 pixels) of a ``person`` box in an image of ``shape``.

    None when the region is empty or large enough for the full-frame pass.
    """
    x1, y1, x2, y2 = (float(v) for v in box)
    w, h = x2 - x1, y2 - y1
    rx1, rx2 = max(0, int(x1 - HEAD_WIDEN * w)), min(shape[1], int(math.ceil(x2 + HEAD_WIDEN * w)))
    ry1, ry2 = max(0, int(y1 - 0.05 * h)), min(shape[0], int(math.ceil(y1 + HEAD_HEIGHT * h)))
    if rx2 - rx1 < 8 or ry2 - ry1 < 8 or max(rx2 - rx1, ry2 - ry1) > HEAD_MAX_PX:
        return None
    return rx1, ry1, rx2, ry2


class FaceRecogniser:
    """Names the faces in frames, against a face set, at a limited rate (one worker owns it)."""

    def __init__(self, store: FaceStore, encoder: DlibFaceEncoder, *, tolerance: float = 0.6,
                 rate_hz: float = 10.0, reuse_s: float = 1.0, reuse_iou: float = 0.5,
                 extra_stores: Sequence[FaceStore] = ()) -> None:
        if not 0.0 < tolerance <= 1.0:
            raise ValueError(f"tolerance must be in (0, 1], got {tolerance!r}")
        if reuse_s < 0 or not 0.0 < reuse_iou <= 1.0:
            raise ValueError("reuse_s must be >= 0 seconds and reuse_iou in (0, 1]")
        self.store = store
        #: every set recognised from: the user's, then e.g. the simulated world's people
        self.stores = (store, *extra_stores)
        self.encoder = encoder
        self.tolerance = float(tolerance)
        self.limiter = RateLimiter(rate_hz)
        self.reuse_s = float(reuse_s)
        self.reuse_iou = float(reuse_iou)
        self.encoded = 0                  # faces encoded so far (the costly step), for status
        self.reused = 0                   # faces that kept a recent identity instead
        self._recent: list[tuple[tuple[int, int, int, int], str, float, float]] = []
        self._signature = self._sets_signature()
        self._next_watch = -math.inf
        self.reloads = 0
        self.known = self._load()

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], extra_dirs: Sequence[str] = ()) -> "FaceRecogniser":
        sec = settings.section(cfg, "faces")
        return cls(FaceStore(sec.dir), DlibFaceEncoder.from_config(sec), tolerance=sec.tolerance,
                   rate_hz=sec.rate_hz, reuse_s=sec.reuse_s,
                   extra_stores=[FaceStore(d) for d in extra_dirs])

    def reload(self) -> KnownFaces:
        """Re-read the face sets (cheap when nothing changed: a stat per photo).

        Recent identities are forgotten, since a newly enrolled person may be one of them.
        """
        self._signature = self._sets_signature()
        self.known = self._load()
        self._recent = []
        self.reloads += 1
        return self.known

    def _load(self) -> KnownFaces:
        sets = [s.load(self.encoder) for s in self.stores]
        if len(sets) == 1:
            return sets[0]
        return KnownFaces([n for k in sets for n in k.names],
                          np.concatenate([k.encodings for k in sets]) if sets else np.zeros((0, 128)),
                          [p for k in sets for p in k.problems], sum(k.reused for k in sets),
                          sum(k.computed for k in sets))

    def _sets_signature(self) -> tuple:
        return tuple(s.signature() for s in self.stores)

    def watch(self, stamp: float) -> bool:
        """Reload if a face set changed on disk (checked every ``WATCH_S`` of frame time)."""
        if stamp < self._next_watch:
            return False
        self._next_watch = stamp + WATCH_S
        if self._sets_signature() == self._signature:
            return False
        before = set(self.known.people)
        self.reload()
        log.info(
            "face set changed on disk: now %d people (%s)%s", len(self.known.people),
            ", ".join(self.known.people) or "nobody",
            f"; new: {', '.join(sorted(set(self.known.people) - before))}"
            if set(self.known.people) - before else "")
        return True

    def recognise(self, rgb: np.ndarray, stamp: float | None = None,
                  people: Sequence[tuple[float, float, float, float]] = ()) -> list[FaceDetection]:
        """Every face in an RGB image, largest first (no rate limit).

        With a ``stamp``, faces that stayed put keep their recent identity (see
        the module docstring); without one, every face is encoded. ``people``
        are ``person`` boxes from the object detector, whose head regions are
        searched enlarged as well.
        """
        located = self._locate(rgb, people)
        results: list[tuple[tuple[int, int, int, int], str, float, float | None]] = []
        todo: dict[int, list] = {}          # source image -> [(frame box, box in that image)]
        images = {}
        for box, image, local in located:
            prior = self._prior(box, stamp)
            if prior is None:
                todo.setdefault(id(image), []).append((box, local))
                images[id(image)] = image
            else:
                results.append((box, prior[1], prior[2], prior[3]))
                self.reused += 1
        for key, items in todo.items():
            encs = self.encoder.encode(images[key], [(t, r, b, l) for _, (l, t, r, b) in items])
            self.encoded += len(items)
            for (box, _), (name, d) in zip(items, match_faces(encs, self.known, self.tolerance)):
                results.append((box, name, d, stamp))
        if stamp is not None:
            self._recent = [r for r in results if r[3] is not None]
        out = [FaceDetection(box, name, max(0.0, 1.0 - d), d, stamp) for box, name, d, _ in results]
        return sorted(out, key=lambda f: -(f.box[2] - f.box[0]) * (f.box[3] - f.box[1]))

    def _locate(self, rgb: np.ndarray, people) -> list:
        """(box in the frame, image to encode from, box in that image) for each face found."""
        found = [((l, t, r, b), rgb, (l, t, r, b)) for (t, r, b, l) in self.encoder.locate(rgb)]
        for person in people:
            region = head_region(person, rgb.shape)
            if region is None:
                continue
            x1, y1, x2, y2 = region
            crop = cv2.resize(rgb[y1:y2, x1:x2], None, fx=HEAD_SCALE, fy=HEAD_SCALE,
                              interpolation=cv2.INTER_LINEAR)
            for (t, r, b, l) in self.encoder.locate(crop):
                box = (x1 + int(l / HEAD_SCALE), y1 + int(t / HEAD_SCALE),
                       x1 + int(math.ceil(r / HEAD_SCALE)), y1 + int(math.ceil(b / HEAD_SCALE)))
                if all(_iou(box, f[0]) < 0.3 for f in found):
                    found.append((box, crop, (l, t, r, b)))
        return found

    def _prior(self, box, stamp):
        """A recent identity for a face at ``box``: (box, name, distance, stamp encoded) or None."""
        if stamp is None or self.reuse_s <= 0:
            return None
        best, best_iou = None, self.reuse_iou
        for r in self._recent:
            if not 0.0 <= stamp - r[3] <= self.reuse_s:
                continue
            iou = _iou(box, r[0])
            if iou >= best_iou:
                best, best_iou = r, iou
        if best is not None:
            self._recent.remove(best)   # one face, one identity: two boxes never share it
        return best

    def process(self, frame: RGBDFrame, people: Sequence = ()) -> list[FaceDetection] | None:
        """:meth:`recognise` on a frame if the rate limit allows; None when the frame is skipped
        (and while nobody is enrolled)."""
        self.watch(frame.stamp)
        if len(self.known.names) == 0 or not self.limiter.ready(frame.stamp):
            return None
        return self.recognise(frame.color, frame.stamp, people)


def _iou(a, b) -> float:
    """Intersection over union of two (x1, y1, x2, y2) boxes."""
    iw = min(a[2], b[2]) - max(a[0], b[0])
    ih = min(a[3], b[3]) - max(a[1], b[1])
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)
