"""AprilTag bin markers: detection with pose, and tag ids as named destinations.

Bins carry tag36h11 markers so that "put it in the banana bin" needs no map of
the bins: the robot looks for the tag whose id the config names "banana bin".
:class:`TagDetector` wraps pupil-apriltags (an optional extra, imported when a
detector is built, so that the daemon starts without it when tags are not
used) and gives each tag its pose in the camera frame from the configured tag
size, and in the world frame through the frame's camera pose and the base's
pose at the frame's capture stamp — the same chain as object localisation
(:mod:`.localise`).

Pose conventions (pupil-apriltags'): the tag frame has its origin at the
tag's centre, x to the right and y down as the tag is read, z into the tag,
so the tag's outward normal — the side the robot should approach from — is
−z. ``tags.size_m`` is the side of the black square (the outer edge of the
black border), not of the white quiet zone.

A detector is not thread-safe (the C detector keeps scratch state): one
perception worker owns each instance.
"""

from __future__ import annotations

import atexit
import threading
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np

from .. import settings
from ..drivers.types import Intrinsics, Pose2D, RGBDFrame
from ..errors import FetchdError
from ..targets import TAG_PREFIX, tag_reference
from .geometry import camera_to_world
from .localise import LocalisationError, PoseSource, lookup_pose
from .pose_buffer import PoseLookupError
from .targets import normalise_name

__all__ = ["TagDetection", "TagDetector", "Destinations", "resolve_destination",
           "UnknownDestinationError", "TagDetectorUnavailable", "FAMILY_SIZES"]

#: number of distinct ids per family, for checking a tag id against what can exist
FAMILY_SIZES = {"tag36h11": 587, "tag25h9": 35, "tag16h5": 30, "tagCircle21h7": 38,
                "tagCircle49h12": 65535, "tagStandard41h12": 2115, "tagStandard52h13": 48714,
                "tagCustom48h12": 42211}


class TagDetectorUnavailable(FetchdError):
    """pupil-apriltags is not installed (the message says how to install it)."""


class UnknownDestinationError(FetchdError):
    """A destination name no tag stands for; the message lists those that do."""


# ---------------------------------------------------------------- destinations

class Destinations:
    """Tag id ↔ destination name, from ``tags.destinations`` (validated by the config schema)."""

    def __init__(self, items: Iterable[Mapping[str, Any]] | Mapping[int, str] = (),
                 family: str = "tag36h11") -> None:
        pairs = items.items() if isinstance(items, Mapping) else ((i["id"], i["name"]) for i in items)
        self.family = family
        self._names: dict[int, str] = {}
        self._ids: dict[str, int] = {}
        for tag_id, name in pairs:
            key = normalise_name(name)
            if int(tag_id) in self._names or key in self._ids:
                raise ValueError(f"destination {name!r} / tag {tag_id} is listed twice")
            self._names[int(tag_id)] = str(name)
            self._ids[key] = int(tag_id)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "Destinations":
        sec = settings.section(cfg, "tags")
        return cls(sec.destinations, sec.family)

    def name_of(self, tag_id: int) -> str | None:
        return self._names.get(int(tag_id))

    def known(self) -> list[tuple[int, str]]:
        return sorted(self._names.items())

    def check_id(self, tag_id: int) -> int:
        """``tag_id``, if the family has such a tag; else :class:`UnknownDestinationError`."""
        limit = FAMILY_SIZES.get(self.family)
        if limit is not None and tag_id >= limit:
            raise UnknownDestinationError(
                f"there is no tag {tag_id} in family {self.family} (ids 0–{limit - 1})")
        return tag_id

    def resolve(self, text: str) -> int:
        """The tag id that ``text`` names: a configured destination name (case, separators and
        a leading "the" ignored) or a tag reference (:func:`fetchd.targets.tag_reference`)."""
        raw = str(text).strip()
        tag_id = tag_reference(raw)
        if tag_id is not None:
            return self.check_id(tag_id)
        key = normalise_name(raw)
        if key.startswith("the "):
            key = key[4:]
        if key in self._ids:
            return self._ids[key]
        known = ", ".join(f"{n!r} (tag {i})" for i, n in self.known()) or "none configured"
        raise UnknownDestinationError(
            f"unknown destination {text!r}; known destinations: {known} "
            f"(set tags.destinations in the config), or name a tag as '{TAG_PREFIX}N'")


def resolve_destination(text: str, destinations: Destinations | Mapping[str, Any]) -> int:
    """``resolve_destination("banana bin", cfg)`` → 2; accepts a :class:`Destinations` or a config."""
    if not isinstance(destinations, Destinations):
        destinations = Destinations.from_config(destinations)
    return destinations.resolve(text)


# ---------------------------------------------------------------- detection

@dataclass(frozen=True)
class TagDetection:
    """One decoded tag.

    ``corners`` are the four image corners (4×2 pixels, in pupil-apriltags'
    order, wrapping counter-clockwise); ``camera_from_tag`` the tag's 4×4 pose
    in the camera optical frame; ``world_from_tag`` its pose in the world
    (None unless a base pose was given); ``destination`` the configured name
    of this id, if any. ``decision_margin`` and ``hamming`` (bits corrected)
    say how clean the decode was; ``pose_error`` is the detector's
    reprojection residual of the pose fit.
    """

    tag_id: int
    family: str
    corners: np.ndarray
    center: tuple[float, float]
    hamming: int
    decision_margin: float
    camera_from_tag: np.ndarray
    pose_error: float
    world_from_tag: np.ndarray | None = None
    destination: str | None = None
    stamp: float | None = None

    @property
    def distance(self) -> float:
        """Metres from the camera's optical centre to the tag's centre."""
        return float(np.linalg.norm(self.camera_from_tag[:3, 3]))

    @property
    def world_position(self) -> tuple[float, float, float] | None:
        if self.world_from_tag is None:
            return None
        return tuple(float(v) for v in self.world_from_tag[:3, 3])

    @property
    def world_normal(self) -> tuple[float, float, float] | None:
        """Unit vector out of the tag's face (the side it is read from), in the world."""
        if self.world_from_tag is None:
            return None
        return tuple(float(v) for v in -self.world_from_tag[:3, 2])

    def to_dict(self) -> dict:
        """The JSON form for events: ``confidence`` is the decision margin scaled to [0, 1]
        (a clean, well-lit tag decodes with a margin near or above 100)."""
        out = {"tag": self.tag_id, "family": self.family, "destination": self.destination,
               "confidence": round(min(1.0, self.decision_margin / 100.0), 4),
               "distance": round(self.distance, 4), "stamp": self.stamp,
               "corners": [[round(float(x), 2), round(float(y), 2)] for x, y in self.corners]}
        if self.world_from_tag is not None:
            out["world"] = [round(v, 4) for v in self.world_position]
        return out


#: pupil-apriltags detectors, kept for the life of the process: its Detector.__del__ frees the
#: tag families before the detector that still references them, which intermittently
#: segfaults (pupil-labs/apriltags#46, #52; fixed the same way in the duckietown fork, PR #26).
#: A detector is never destroyed, so it is shared by settings instead of built per user.
_DETECTORS: dict[tuple, Any] = {}
_DETECTORS_LOCK = threading.Lock()


def _disarm_detectors() -> None:
    """At exit, stop the interpreter's final collection from running that ``__del__``.

    Keeping the detectors alive only moves the bug to shutdown: clearing this
    module's globals then runs ``Detector.__del__``, whose use-after-free
    (valgrind: ``quick_decode_uninit`` writing into the family
    ``tag36h11_destroy`` just freed) corrupts the heap, and the process aborts
    ("corrupted size vs. prev_size") with exit status 134 after a clean run.
    With the pointer cleared ``__del__`` does nothing; the process is ending,
    so the memory goes back with it.
    """
    with _DETECTORS_LOCK:
        for det, _ in _DETECTORS.values():
            det.tag_detector_ptr = None


atexit.register(_disarm_detectors)


#: 'auto' decimation finds quads in an image about this wide (px): see TagDetector.decimation_for
AUTO_DECIMATED_WIDTH = 320


def _shared_detector(module, family: str, threads: int, decimate: float):
    key = (family, threads, decimate)
    with _DETECTORS_LOCK:
        if key not in _DETECTORS:
            _DETECTORS[key] = (module.Detector(families=family, nthreads=threads,
                                               quad_decimate=decimate, refine_edges=1),
                               threading.Lock())
        return _LockedDetector(*_DETECTORS[key])


class _LockedDetector:
    """One shared C detector must not run two images at once (its buffers are per detector)."""

    def __init__(self, det, lock: threading.Lock) -> None:
        self._det, self._lock = det, lock

    def detect(self, *args, **kwargs):
        with self._lock:
            return self._det.detect(*args, **kwargs)


class TagDetector:
    """pupil-apriltags with fetchd's config, pose and destinations (see the module docstring)."""

    def __init__(self, family: str = "tag36h11", size_m: float = 0.173, *,
                 destinations: Destinations | None = None, threads: int = 1,
                 decimate: float | str = "auto", min_margin: float = 20.0) -> None:
        if family not in FAMILY_SIZES:
            raise ValueError(f"unknown tag family {family!r}; known: {', '.join(FAMILY_SIZES)}")
        if not size_m > 0:
            raise ValueError(f"tag size must be positive metres, got {size_m!r}")
        try:
            import pupil_apriltags
        except ImportError as exc:
            raise TagDetectorUnavailable(
                "AprilTag detection needs pupil-apriltags: pip install 'fetchd[tags]' "
                f"(or pip install pupil-apriltags): {exc}") from exc
        self.family = family
        self.size_m = float(size_m)
        self.destinations = destinations or Destinations(family=family)
        # a low decision margin is how tag-like clutter (a chequered shirt) decodes; drop it
        self.min_margin = float(min_margin)
        if decimate != "auto" and not (isinstance(decimate, (int, float)) and decimate >= 1.0):
            raise ValueError(f"tag decimation must be a number >= 1 or 'auto', got {decimate!r}")
        self.decimate = decimate
        self._module, self._threads = pupil_apriltags, int(threads)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "TagDetector":
        sec = settings.section(cfg, "tags")
        return cls(sec.family, sec.size_m, destinations=Destinations.from_config(sec),
                   threads=sec.threads, decimate=sec.decimate)

    def detect(self, image: np.ndarray, intrinsics: Intrinsics, *,
               camera_pose: np.ndarray | None = None, base_pose: Pose2D | None = None,
               stamp: float | None = None) -> list[TagDetection]:
        """Tags in an RGB (H×W×3) or grey (H×W) uint8 image, sorted by id.

        With ``camera_pose`` (optical → base) and ``base_pose`` (the base in the
        world at capture) each detection also carries its world pose.
        """
        gray = _to_gray(image)
        params = (intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy)
        raw = self._detector_for(gray.shape[1]).detect(gray, estimate_tag_pose=True, camera_params=params,
                                                       tag_size=self.size_m)
        world_from_cam = None
        if camera_pose is not None and base_pose is not None:
            world_from_cam = camera_to_world(camera_pose, base_pose)
        out = []
        for d in raw:
            if d.decision_margin < self.min_margin:
                continue
            cam_from_tag = np.eye(4)
            cam_from_tag[:3, :3] = d.pose_R
            cam_from_tag[:3, 3] = np.asarray(d.pose_t, dtype=np.float64).reshape(3)
            out.append(TagDetection(
                tag_id=int(d.tag_id), family=self.family,
                corners=np.asarray(d.corners, dtype=np.float64).copy(),
                center=(float(d.center[0]), float(d.center[1])), hamming=int(d.hamming),
                decision_margin=float(d.decision_margin), camera_from_tag=cam_from_tag,
                pose_error=float(d.pose_err),
                world_from_tag=None if world_from_cam is None else world_from_cam @ cam_from_tag,
                destination=self.destinations.name_of(int(d.tag_id)), stamp=stamp))
        return sorted(out, key=lambda t: t.tag_id)

    def decimation_for(self, width: int) -> float:
        """The quad decimation for an image ``width`` px wide.

        Why 'auto' scales with the image: decimation trades range for time, and
        a tag is found only while its cells span enough pixels of the
        *decimated* image. Measured in the simulator (0.173 m tag, head at
        -0.35 rad): at 320x240, decimation 2 found it out to 4 m head-on and
        2.5 m at 50° off its normal, decimation 1 out to 5 m and 3.5 m, for
        ~11 ms a frame instead of ~3 ms — what 640x480 at decimation 2 costs
        and reaches. So 'auto' decimates every image to about 320 px wide.
        """
        if self.decimate != "auto":
            return float(self.decimate)
        return float(max(1, round(width / AUTO_DECIMATED_WIDTH)))

    def _detector_for(self, width: int) -> "_LockedDetector":
        return _shared_detector(self._module, self.family, self._threads, self.decimation_for(width))

    def detect_frame(self, frame: RGBDFrame, poses: PoseSource) -> list[TagDetection]:
        """Tags in a frame, placed in the world with the base's pose at the frame's stamp.

        Raises :class:`~.localise.LocalisationError` when the pose source has no
        pose at the stamp (a tag put in the wrong place is worse than none);
        call :meth:`detect` without a base pose for camera-frame poses only.
        """
        try:
            pose = lookup_pose(poses, frame.stamp)
        except PoseLookupError as exc:
            raise LocalisationError(f"cannot place tags from frame {frame.seq}: {exc}") from exc
        return self.detect(frame.color, frame.intrinsics, camera_pose=frame.camera_pose,
                           base_pose=pose, stamp=frame.stamp)


def _to_gray(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise ValueError(f"tag detection needs a uint8 image, got {img.dtype}")
    if img.ndim == 3 and img.shape[2] == 3:
        import cv2
        return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    if img.ndim == 2:
        return np.ascontiguousarray(img)
    raise ValueError(f"tag detection needs an H×W or H×W×3 image, got shape {img.shape}")
