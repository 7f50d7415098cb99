"""The perception worker: camera frames in, stamped detections and world targets out.

It runs on its own thread, never the control loop's: ``camera.read`` blocks
until the next frame, the detector runs at ``perception.rate_hz`` at most, and
each detection is placed in the world with the robot pose *at the frame's
capture stamp* from the pose buffer that the control loop fills every tick.
Other consumers (the navigator) register frame listeners, called after
detection with the frame and its detections. On a wall clock they must be
quick (the navigator hands the frame to its own thread); on a lockstep clock
the navigator plans inline, while the simulated camera holds sim time.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from typing import Any, Callable, Mapping

from ..clock import Clock
from ..drivers.interfaces import Camera
from ..drivers.types import RGBDFrame
from ..errors import DriverError, DriverTimeout
from ..events import EventBus
from ..targets import Target
from .facings import TagFacings
from .faces import UNKNOWN
from .localise import LocalisationError, TargetTracker
from .pose_buffer import PoseBuffer
from .results import Detection

log = logging.getLogger(__name__)

FRAME_TIMEOUT = 2.0  # seconds of daemon clock to wait for a frame before counting a miss


def _corner_box(corners) -> tuple[float, float, float, float]:
    xs, ys = [float(c[0]) for c in corners], [float(c[1]) for c in corners]
    return min(xs), min(ys), max(xs), max(ys)


class PerceptionWorker:
    """Camera → detector → tracker, on one thread, with events and a status block."""

    def __init__(self, config: Mapping[str, Any], camera: Camera, detector: Any, poses: PoseBuffer,
                 events: EventBus, clock: Clock, *, tags: Any = None, faces: Any = None) -> None:
        sec = config["perception"]
        self.camera = camera
        self.detector = detector
        #: the classes the object detector finds: the estimates a frame of its can refute
        self._detector_names = frozenset(getattr(detector, "names", ()))
        self.poses = poses
        self.events = events
        self.clock = clock
        self.tracker = TargetTracker.from_config(sec)
        #: optional AprilTag detector (fetchd.perception.tags.TagDetector) and face recogniser
        #: (fetchd.perception.faces.FaceRecogniser); each publishes its own events
        self.tags = tags
        self.faces = faces
        self.tag_detections = 0
        self.face_detections = 0
        self._period = 1.0 / float(sec["rate_hz"])
        self._next_detect = -float("inf")
        self._listeners: list[Callable[[RGBDFrame, tuple | None], None]] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        #: which way each tag seen faces (its outward normal's map heading), for the approach to its bin
        self._facings = TagFacings()
        self.latest: RGBDFrame | None = None
        self.latest_detections: tuple = ()
        self._confirmed: dict = {}
        self._confirmed_list: list[dict] = []
        #: targets withdrawn by a consumer (:meth:`withdraw`) whose tracks this thread has yet to drop
        self._withdrawn: set[str] = set()
        self.frames = 0
        self.detections_run = 0
        self.misses = 0
        self.refutations = 0        #: confirmed object estimates withdrawn (see .refutation)
        self.last_error: str | None = None
        self._detect_stamps: deque[float] = deque(maxlen=20)
        self._timings: deque[float] = deque(maxlen=50)

    def add_listener(self, fn: Callable[[RGBDFrame, tuple | None], None]) -> None:
        """``fn(frame, detections)`` after each frame; detections is None when the detector
        skipped this frame (it runs at ``perception.rate_hz`` at most)."""
        self._listeners.append(fn)

    # -- thread -------------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is None:
            if not self.clock.realtime and self.camera.pace_to_reader(True):
                log.info("perception: lockstep clock; sim time waits for each frame to be processed")
            self._thread = threading.Thread(target=self._run, name="fetchd-perception", daemon=True)
            self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self.camera.pace_to_reader(False)
        if self._thread is not None:
            self._thread.join(timeout)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.step()
            except Exception as exc:  # keep perceiving; say what went wrong
                self.last_error = f"{type(exc).__name__}: {exc}"
                log.exception("perception step failed")

    def step(self) -> RGBDFrame | None:
        """Read one frame and process it (the thread's body; tests call it directly)."""
        try:
            frame = self.camera.read(FRAME_TIMEOUT)
        except DriverTimeout as exc:
            self.misses += 1
            self.last_error = str(exc)
            return None
        except DriverError as exc:
            self.misses += 1
            self.last_error = str(exc)
            # a broken camera must not spin this thread; wait a frame time on the daemon clock
            # (passively on a lockstep clock: this thread must not take over stepping the world)
            wait = getattr(self.clock, "wait_until", None) if not self.clock.realtime else None
            (wait or self.clock.sleep_until)(self.clock.now() + self._period)
            return None
        with self._lock:
            self.latest = frame
            self.frames += 1
        found: list = []       # this frame's detections of every kind, for the listeners
        ran = False
        due = frame.stamp >= self._next_detect - 0.1 * self._period
        # a tenth of a period of slack: frame stamps land on physics steps or sensor ticks,
        # so "one period later" may come a hair early and must not skip that frame
        if due:
            self._next_detect = frame.stamp + self._period
            if self.detector is not None:
                found += self._detect(frame)
                ran = True
            if self.tags is not None:
                found += self._detect_tags(frame)
                ran = True
        if self.faces is not None:
            # people the detector found (this frame's, or the last detection's): their heads are
            # searched closer, so a face across the room is still recognised
            source = found if ran else self.latest_detections
            people = [d.box for d in source if d.class_name == "person"]
            faces = self._recognise_faces(frame, people)
            if faces is not None:
                found += faces
                ran = True
        detections = tuple(found) if ran else None
        for fn in self._listeners:
            try:
                fn(frame, detections)
            except Exception:
                log.exception("frame listener failed")
        return frame

    def _detect(self, frame: RGBDFrame) -> tuple:
        t0 = time.perf_counter()
        source = frame if getattr(self.detector, "takes_frame", False) else frame.color
        result = self.detector.detect(source)
        targets = self._track(frame, result.detections, self._detector_names.__contains__)
        with self._lock:
            self._timings.append((time.perf_counter() - t0) * 1000.0)
            self._detect_stamps.append(frame.stamp)
            self.detections_run += 1
            self.latest_detections = tuple(result.detections)
        placed = {t.class_name: t for t in targets}
        for det in result.detections:
            t = placed.get(det.class_name)
            self.events.publish("detection", **{"class": det.class_name}, confidence=det.confidence,
                                box=list(det.box), stamp=frame.stamp,
                                world=None if t is None else list(t.position),
                                confirmed=bool(t and t.confirmed))
        return tuple(result.detections)

    def _track(self, frame: RGBDFrame, detections, looks_for: Callable[[str], bool] | None = None) -> list:
        """Fold detections into the tracker and refresh the confirmed snapshot other threads read.

        Objects, tags and named people share the one tracker, each under its
        target's text (``str(Target)``, :mod:`fetchd.targets`), so navigation
        approaches a bin or a person by the same rules — box depth, pose at the
        capture stamp, confirmation — as a cup. ``looks_for``: the classes the
        object detector finds, whose estimates a frame that shows their spot
        empty counts against (:mod:`.refutation`); tags and faces pass none,
        since a bin's tag half hidden by the carried object is still there.
        """
        # the tracker is touched only on this thread; other threads read the snapshot below
        with self._lock:
            withdrawn, self._withdrawn = self._withdrawn, set()
        for key in withdrawn:
            self.tracker.reset(key)
        targets = self.tracker.observe(frame, detections, self.poses, looks_for=looks_for)
        for gone in self.tracker.refuted:
            self.refutations += 1
            log.info("perception: %s estimate at (%.2f, %.2f, %.2f) withdrawn: its spot was in plain "
                     "view in %d frames running with nothing detected there", gone.class_name,
                     *gone.position, self.tracker.refute_misses)
            self.events.publish("detection", **{"class": gone.class_name}, refuted=True,
                                world=list(gone.position), stamp=frame.stamp)
        with self._lock:
            # a withdrawal that came in while this frame was tracked drops its tracks next frame;
            # until then the snapshot leaves them out
            kept = [t for t in self.tracker.targets(confirmed_only=True) if t.class_name not in self._withdrawn]
            confirmed = {}
            for t in kept:
                best = confirmed.get(t.class_name)
                if best is None or (t.n_observations, t.confidence) > (best.n_observations, best.confidence):
                    confirmed[t.class_name] = t
            self._confirmed = confirmed
            self._confirmed_list = [t.to_dict() for t in kept]
        return targets

    def withdraw(self, key: str, why: str) -> bool:
        """Forget every estimate of target ``key`` (its text: ``banana``, ``tag:0``) on a consumer's
        evidence that it is wrong, so the next search for it starts from what the camera sees;
        returns whether a confirmed one was held. Any thread: ``best`` stops answering at once,
        and the tracks go before the next frame is tracked.

        Why a consumer's word: a bin's estimate is the tag's sighting placed on the map, and when
        the map has moved since (a localisation error) the robot stands where the map says the
        bin is and sees no tag, looks round, turns the base, and goes back to the same wrong spot
        (random world 11: three approaches ended 2.5 m from the bin by truth). Only the consumer
        knows it stood there and looked; tags are never refuted by a frame alone, since one half
        hidden by the carried object is still there."""
        with self._lock:
            had = self._confirmed.pop(key, None) is not None
            self._confirmed_list = [d for d in self._confirmed_list if d.get("class") != key]
            self._withdrawn.add(key)
            self._facings.forget(key)
        log.info("perception: %s estimates withdrawn: %s", key, why)
        self.events.publish("detection", **{"class": key}, refuted=True, withdrawn=why,
                            stamp=self.clock.now())
        return had

    def _detect_tags(self, frame: RGBDFrame) -> list[Detection]:
        """Tags in the frame as detections of their :class:`Target` (box: the corners' bounding box)."""
        try:
            tags = self.tags.detect_frame(frame, self.poses)
        except LocalisationError as exc:  # no pose for this frame: skip it, keep perceiving
            self.last_error = str(exc)
            return []
        dets = [Detection(str(Target.tag(tag.tag_id)), -1, 1.0, *_corner_box(tag.corners)) for tag in tags]
        placed = {t.class_name: t for t in self._track(frame, dets)}
        with self._lock:
            for tag, det in zip(tags, dets):
                normal = getattr(tag, "world_normal", None)
                if normal is not None:
                    self._facings.add(det.class_name, normal)
        for tag, det in zip(tags, dets):
            self.tag_detections += 1
            t = placed.get(det.class_name)
            self.events.publish("detection", **{"class": det.class_name}, **tag.to_dict(),
                                confirmed=bool(t and t.confirmed))
        return dets

    def _recognise_faces(self, frame: RGBDFrame, people=()) -> list[Detection] | None:
        """Named faces as detections of their person :class:`Target`; None when the recogniser
        skipped the frame."""
        faces = self.faces.process(frame, people)  # None when its own rate limit skips this frame
        if faces is None:
            return None
        named = [f for f in faces if f.name != UNKNOWN]
        dets = [Detection(str(Target.person(f.name)), -1, float(f.confidence), *map(float, f.box))
                for f in named]
        placed = {t.class_name: t for t in self._track(frame, dets)} if dets else {}
        for face in faces:
            self.face_detections += 1
            key = str(Target.person(face.name))
            t = placed.get(key)
            self.events.publish("detection", **{"class": key}, **face.to_dict(),
                                world=None if t is None else list(t.position),
                                confirmed=bool(t and t.confirmed))
        return dets

    # -- queries ------------------------------------------------------------------------
    def best(self, class_name: str):
        """The best confirmed target of ``class_name`` as of the last detection (any thread)."""
        with self._lock:
            return self._confirmed.get(class_name)

    def facing(self, class_name: str) -> float | None:
        """The map heading (rad) tag ``class_name`` (``tag:ID``) faces, from its recent sightings
        (:mod:`.facings`), or None (not a tag, not seen, or sightings that disagree); any thread."""
        with self._lock:
            return self._facings.heading(class_name)

    def status(self) -> dict:
        with self._lock:
            stamps = list(self._detect_stamps)
            timings = sorted(self._timings)
            targets = list(self._confirmed_list)
        span = stamps[-1] - stamps[0] if len(stamps) > 1 else 0.0
        rate = (len(stamps) - 1) / span if span > 0 else 0.0
        described = (self.detector.describe() if self.detector is not None else
                     {"backend": None, "note": "object detection is off: no perception.model"})
        return {"detector": described, "rate_hz": rate, "frames": self.frames,
                "detections_run": self.detections_run, "misses": self.misses,
                "refutations": self.refutations,
                "detect_ms_p50": timings[len(timings) // 2] if timings else 0.0,
                "last_error": self.last_error,
                "targets": targets,
                "tags": None if self.tags is None else {"detections": self.tag_detections},
                "faces": None if self.faces is None else {"detections": self.face_detections,
                                                          "known": sorted(set(self.faces.known.names))}}
