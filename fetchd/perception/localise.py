"""Placing detections in the world, and fusing repeated placements of one target.

:func:`localise_box` turns a box in an :class:`~fetchd.drivers.types.RGBDFrame`
into a world position: robust depth over the box's core
(:func:`.geometry.box_depth`), back-projection through the colour intrinsics,
the frame's own optical → base transform, and the base's pose *at the frame's
capture stamp* from a :class:`~.pose_buffer.PoseBuffer`. Using the latest pose
instead is the naive approach that smeared detections on the original robot;
the tests measure both.

:class:`TargetTracker` fuses the localisations of repeated detections. The
"seen in N frames within T seconds" rule is D's :class:`~.confirmation.TargetConfirmer`,
run per track rather than per class so that two bananas a metre apart are two
targets, each confirmed on its own evidence; the tracker adds only the
association (a new placement joins the nearest track of its class within
``gate`` metres) and the fusion (per-axis median of the track's placements
within the confirmation window, which shrugs off the odd placement that
caught the background).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterable, Mapping, Union

import numpy as np

from ..drivers.types import Pose2D, RGBDFrame
from ..errors import FetchdError
from .confirmation import TargetConfirmer
from .geometry import DepthRegistration, box_point, pose2d_matrix, transform_points
from .pose_buffer import PoseBuffer, PoseLookupError
from .refutation import MISSES, Refuter
from .results import Detection

__all__ = ["Localisation", "LocalisationError", "localise_box", "localise_detection",
           "register_frame", "lookup_pose", "PoseSource", "TrackedTarget", "TargetTracker"]

#: where the base pose comes from: a buffer (looked up at the frame's stamp), a fixed
#: pose (tests, a robot known to stand still) or any callable ``stamp → Pose2D``
PoseSource = Union[PoseBuffer, Pose2D, Callable[[float], Pose2D]]


class LocalisationError(FetchdError):
    """A detection could not be placed: no depth in its box, or no pose at its stamp."""


@dataclass(frozen=True)
class Localisation:
    """Where one detection is, in three frames, with the evidence.

    ``confidence`` is the fraction of the box core that supports the depth
    (see :class:`.geometry.DepthEstimate`) times the detection's own
    confidence: a half-occluded object or a box full of background scores low.
    """

    world: tuple[float, float, float]
    base: tuple[float, float, float]
    camera: tuple[float, float, float]
    base_pose: Pose2D
    stamp: float
    n_valid: int
    n_inliers: int
    depth_spread: float
    confidence: float

    def to_dict(self) -> dict:
        return {"world": [round(v, 4) for v in self.world], "stamp": self.stamp,
                "n_valid": self.n_valid, "confidence": round(self.confidence, 4)}


def lookup_pose(poses: PoseSource, stamp: float) -> Pose2D:
    """The base pose at ``stamp`` from any :data:`PoseSource` (lookup errors propagate)."""
    if isinstance(poses, Pose2D):
        return poses
    if isinstance(poses, PoseBuffer):
        return poses.pose_at(stamp)
    return poses(stamp)


def register_frame(frame: RGBDFrame, registration: DepthRegistration | None) -> RGBDFrame:
    """The frame with its depth registered to colour (unchanged when ``registration`` is None).

    Done once per frame, before its boxes are localised, since it touches every pixel.
    """
    if registration is None:
        return frame
    return replace(frame, depth=registration.apply(frame.depth, frame.intrinsics))


def localise_box(frame: RGBDFrame, box, poses: PoseSource, *, detection_confidence: float = 1.0,
                 core: float = 0.5, min_valid: int = 5) -> Localisation:
    """World position of the object in ``box`` (x1, y1, x2, y2 pixels) of a registered frame.

    Raises :class:`LocalisationError` when the box core has fewer than
    ``min_valid`` depth pixels or the pose source has no pose at ``frame.stamp``.
    """
    found = box_point(frame.depth, box, frame.intrinsics, core=core, min_valid=min_valid)
    if found is None:
        raise LocalisationError(
            f"no depth in the core of box {tuple(round(float(b), 1) for b in box)} "
            f"(fewer than {min_valid} valid pixels) in frame {frame.seq} at t={frame.stamp:.3f}")
    p_cam, est = found
    try:
        pose = lookup_pose(poses, frame.stamp)
    except PoseLookupError as exc:
        raise LocalisationError(f"cannot place a detection from frame {frame.seq}: {exc}") from exc
    p_base = transform_points(frame.camera_pose, p_cam)
    p_world = transform_points(pose2d_matrix(pose), p_base)
    return Localisation(world=tuple(float(v) for v in p_world), base=tuple(float(v) for v in p_base),
                        camera=tuple(float(v) for v in p_cam), base_pose=pose, stamp=frame.stamp,
                        n_valid=est.n_valid, n_inliers=est.n_inliers, depth_spread=est.spread,
                        confidence=est.support * float(detection_confidence))


def localise_detection(frame: RGBDFrame, det: Detection, poses: PoseSource, **kw) -> Localisation:
    """:func:`localise_box` for a detector's :class:`~.results.Detection`."""
    return localise_box(frame, det.box, poses, detection_confidence=det.confidence, **kw)


# ---------------------------------------------------------------- fusion

@dataclass(frozen=True)
class TrackedTarget:
    """One physical target as fused so far.

    ``position`` is the per-axis median of the placements in the track's
    window; ``spread`` the median distance of those placements from it (m);
    ``confirmed`` latches once the track meets the confirmation rule.
    """

    class_name: str
    track_id: int
    position: tuple[float, float, float]
    n_observations: int
    first_stamp: float
    last_stamp: float
    confirmed: bool
    spread: float
    confidence: float
    #: the robot's map pose at the last observation: what a consumer of an old sighting compares
    #: with where the robot is now (the pose buffer holds seconds, a robot may stand at a bin longer)
    seen_from: Pose2D | None = None

    def to_dict(self) -> dict:
        return {"class": self.class_name, "track": self.track_id,
                "world": [round(v, 4) for v in self.position], "stamp": self.last_stamp,
                "observations": self.n_observations, "confirmed": self.confirmed,
                "spread": round(self.spread, 4), "confidence": round(self.confidence, 4)}


class _Track:
    def __init__(self, track_id: int, class_name: str, confirmer: TargetConfirmer) -> None:
        self.id = track_id
        self.class_name = class_name
        self.confirmer = confirmer
        self.obs: deque[tuple[float, np.ndarray, float]] = deque()
        self.first_stamp = math.inf
        self.confirmed = False
        self.seen_from: Pose2D | None = None

    def position(self) -> np.ndarray:
        return np.median(np.stack([p for _, p, _ in self.obs]), axis=0)

    def add(self, det: Detection, loc: Localisation, window: float) -> None:
        self.obs.append((loc.stamp, np.asarray(loc.world, dtype=np.float64), loc.confidence))
        self.first_stamp = min(self.first_stamp, loc.stamp)
        self.seen_from = loc.base_pose          # the snapshot's last_stamp is this observation's
        while self.obs and loc.stamp - self.obs[0][0] > window:
            self.obs.popleft()
        if self.class_name in self.confirmer.update(loc.stamp, [det]):
            self.confirmed = True

    def snapshot(self) -> TrackedTarget:
        pos = self.position()
        dists = [float(np.linalg.norm(p - pos)) for _, p, _ in self.obs]
        return TrackedTarget(self.class_name, self.id, tuple(float(v) for v in pos), len(self.obs),
                             self.first_stamp, self.obs[-1][0], self.confirmed,
                             float(np.median(dists)), float(np.median([c for *_, c in self.obs])),
                             self.seen_from)


class TargetTracker:
    """Associates, confirms and fuses localised detections over frames (not thread-safe:
    one perception worker owns it).

    ``frames``/``window`` are the confirmation rule (``perception.confirm_frames``
    / ``confirm_window``); ``gate`` (m) is how far a placement may lie from a
    track's fused position and still be the same object. Unconfirmed tracks
    not seen for ``window`` seconds are dropped; confirmed ones are kept (the
    mission may look away and come back) until :meth:`reset`.
    """

    def __init__(self, frames: int = 2, window: float = 2.0, gate: float = 0.3,
                 refute_misses: int = MISSES) -> None:
        if gate <= 0:
            raise ValueError("gate must be positive metres")
        TargetConfirmer(frames, window)            # validate the rule where it is defined
        self.frames = int(frames)
        self.window = float(window)
        self.gate = float(gate)
        self._tracks: list[_Track] = []
        self._ids = itertools.count(1)
        self.failures: list[tuple[Detection, LocalisationError]] = []
        self._refuter = Refuter(refute_misses)
        self.refute_misses = self._refuter.misses
        #: confirmed targets withdrawn by the last :meth:`observe` (see :mod:`.refutation`)
        self.refuted: list[TrackedTarget] = []

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], gate: float = 0.3) -> "TargetTracker":
        rule = TargetConfirmer.from_config(cfg)
        return cls(rule.frames, rule.window, gate, int(cfg.get("refute_misses", MISSES)))

    def update(self, stamp: float,
               observations: Iterable[tuple[Detection, Localisation]]) -> list[TrackedTarget]:
        """Fold one frame's localised detections in; returns the tracks they updated.

        Strongest detections claim tracks first, and a track takes at most one
        placement per frame, so two objects of a class in one frame never merge.
        """
        obs = sorted(observations, key=lambda o: -o[0].confidence)
        taken: set[int] = set()
        touched: list[_Track] = []
        for det, loc in obs:
            p = np.asarray(loc.world, dtype=np.float64)
            best, best_d = None, self.gate
            for tr in self._tracks:
                if tr.class_name != det.class_name or tr.id in taken:
                    continue
                d = float(np.linalg.norm(tr.position() - p))
                if d <= best_d:
                    best, best_d = tr, d
            if best is None:
                best = _Track(next(self._ids), det.class_name, TargetConfirmer(self.frames, self.window))
                self._tracks.append(best)
            best.add(det, loc, self.window)
            taken.add(best.id)
            touched.append(best)
        self._tracks = [t for t in self._tracks
                        if t.confirmed or stamp - t.obs[-1][0] <= self.window]
        return [t.snapshot() for t in touched]

    def observe(self, frame: RGBDFrame, detections: Iterable[Detection], poses: PoseSource, *,
                registration: DepthRegistration | None = None,
                looks_for: Callable[[str], bool] | None = None, **kw) -> list[TrackedTarget]:
        """Localise a frame's detections and :meth:`update` with those that could be placed.

        Detections that could not be placed (no depth, no pose) are kept in
        :attr:`failures` for this frame and do not count towards confirmation:
        a target the robot cannot put on the map is not one it can fetch.

        ``looks_for(class_name)`` says which classes the detector that produced
        ``detections`` would have found in this frame; confirmed targets of those
        classes whose spot the frame shows empty count towards their refutation
        (:mod:`.refutation`), and the ones refuted are dropped and listed in
        :attr:`refuted`. Without it nothing is refuted.
        """
        frame = register_frame(frame, registration)
        detections = list(detections)
        self.failures = []
        placed = []
        for det in detections:
            try:
                placed.append((det, localise_detection(frame, det, poses, **kw)))
            except LocalisationError as exc:
                self.failures.append((det, exc))
        touched = self.update(frame.stamp, placed)
        self.refuted = [] if looks_for is None else self._refute(frame, detections, poses, looks_for,
                                                                 {t.track_id for t in touched})
        return touched

    def _refute(self, frame: RGBDFrame, detections: list[Detection], poses: PoseSource,
                looks_for: Callable[[str], bool], touched: set[int]) -> list[TrackedTarget]:
        try:
            pose = lookup_pose(poses, frame.stamp)
        except PoseLookupError:
            return []
        refuted = []
        for tr in self._tracks:
            if not tr.confirmed or not looks_for(tr.class_name):
                continue
            if tr.id in touched:
                self._refuter.forget(tr.id)        # placed again this frame: it is there
                continue
            boxes = [d.box for d in detections if d.class_name == tr.class_name]
            if self._refuter.check(tr.id, frame, pose, tr.position(), boxes):
                refuted.append(tr.snapshot())
        if refuted:
            gone = {t.track_id for t in refuted}
            self._tracks = [t for t in self._tracks if t.id not in gone]
            for track_id in gone:
                self._refuter.forget(track_id)
        return refuted

    def targets(self, class_name: str | None = None, *,
                confirmed_only: bool = False) -> list[TrackedTarget]:
        return [t.snapshot() for t in self._tracks
                if (class_name is None or t.class_name == class_name)
                and (t.confirmed or not confirmed_only)]

    def best(self, class_name: str) -> TrackedTarget | None:
        """The confirmed target of this class with the most evidence (None if none yet)."""
        found = self.targets(class_name, confirmed_only=True)
        return max(found, key=lambda t: (t.n_observations, t.confidence, t.last_stamp), default=None)

    def reset(self, class_name: str | None = None) -> None:
        """Forget one class's tracks (e.g. after it was grasped) or everything."""
        self._tracks = [t for t in self._tracks if class_name is not None and t.class_name != class_name]
