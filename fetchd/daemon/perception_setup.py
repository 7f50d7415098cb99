"""Choosing and building the perception worker when the daemon starts.

It is built (models loaded, native libraries imported) *before* the control
loop starts: loading holds the interpreter for hundreds of milliseconds, which
must not land between the loop's ticks. The daemon starts it once the loop runs.

The rules a user meets: a configured model that is missing or broken stops
start-up with the model's own error (how to get one); no model at all on the
simulator falls back to the simulator's ground-truth detector and says so in
the log at WARNING and in ``status``; no model on any other driver turns object
detection off, also stated in the log and ``status``, so ``fetchd run`` still
works with no config file.
"""

from __future__ import annotations

import copy
import logging
from typing import Any, Mapping

from ..drivers.registry import DriverSet
from ..errors import FetchdError
from ..events import EventBus
from ..perception.backends import make_detector
from ..perception.pose_buffer import PoseBuffer
from ..perception.worker import PerceptionWorker

log = logging.getLogger(__name__)


def make_perception(config: Mapping[str, Any], drivers: DriverSet, poses: PoseBuffer,
                     events: EventBus) -> PerceptionWorker:
    sec = config["perception"]
    provider = drivers.providers[drivers.choice["camera"]]
    groundtruth = getattr(provider, "groundtruth_detector", None)
    cfg = config
    if sec["detector"] == "yolo" and not sec["model"]:
        if groundtruth is None:
            log.warning("object detection is off: perception.model is empty "
                        "(get a model with `fetchd model export` and set perception.model); "
                        "camera frames still feed the map")
            return PerceptionWorker(config, drivers["camera"], None, poses, events, drivers.clock,
                                    tags=_tags(config), faces=_faces(config, drivers))
        log.warning("NO YOLO MODEL CONFIGURED (perception.model is empty): using the simulator's "
                    "GROUND-TRUTH detector instead of vision; set perception.model to an .onnx file "
                    "to run the real detector")
        cfg = copy.deepcopy(dict(config))
        cfg["perception"]["detector"] = "sim_groundtruth"
    detector = make_detector(cfg, groundtruth)
    log.info("perception: %s", detector.describe())
    return PerceptionWorker(cfg, drivers["camera"], detector, poses, events, drivers.clock,
                            tags=_tags(config), faces=_faces(config, drivers))


def _tags(config: Mapping[str, Any]):
    """The AprilTag detector, or None (with the reason logged) when pupil-apriltags is missing."""
    from ..perception.tags import TagDetector
    try:
        return TagDetector.from_config(config)
    except FetchdError as exc:
        log.warning("AprilTag detection is off: %s", exc)
        return None


def _faces(config: Mapping[str, Any], drivers: DriverSet):
    """The face recogniser, or None when face_recognition is missing.

    With nobody enrolled yet it is a :class:`~fetchd.perception.face_watch.LazyFaceRecogniser`
    that starts the real one when a person is enrolled into the running daemon's
    face set (``fetchctl faces add``), without a restart and without dlib's
    seconds of import at every start. In a simulated world whose driver knows its people's faces, and
    with ``faces.sim_enrol`` on, those people are enrolled in a sim face set in
    the state directory, recognised beside the user's own set — and the log says so.
    """
    import importlib.util
    from pathlib import Path

    from ..perception.face_store import FaceStore
    if importlib.util.find_spec("face_recognition") is None:
        log.warning("face recognition is off: face_recognition is not installed (the 'faces' extra)")
        return None
    photos: dict = {}
    if config["faces"].get("sim_enrol", True):
        for provider in drivers.providers.values():
            photos.update(provider.known_faces())
    own = FaceStore(config["faces"]["dir"])
    if not photos and not any(own.people().values()):
        # nobody to recognise: do not pay dlib's seconds of import until somebody is enrolled
        log.info("face recognition: nobody enrolled yet in %s (add people with `fetchctl faces add "
                 "NAME IMAGE`; the running daemon picks them up)", config["faces"]["dir"])
        from ..perception.face_watch import LazyFaceRecogniser
        return LazyFaceRecogniser(lambda: _recogniser(config, []), [own])
    try:
        from ..perception.faces import DlibFaceEncoder
        encoder = DlibFaceEncoder.from_config(config["faces"])
    except (FetchdError, ImportError) as exc:
        log.warning("face recognition is off: %s", exc)
        return None
    extra = []
    if photos:
        sim_dir = Path(config["daemon"]["state_dir"]) / "sim-faces"
        try:
            _enrol_sim_faces(sim_dir, photos, encoder)
            extra.append(str(sim_dir))
            log.warning("face recognition: the simulated world's people (%s) are enrolled in the "
                        "sim face set %s (faces.sim_enrol); your own set is %s",
                        ", ".join(sorted(photos)), sim_dir, config["faces"]["dir"])
        except (FetchdError, OSError) as exc:
            log.warning("could not enrol the simulated world's people: %s", exc)
    try:
        return _recogniser(config, extra)
    except (FetchdError, OSError) as exc:
        log.warning("face recognition is off: %s", exc)
        return None


def _recogniser(config: Mapping[str, Any], extra_dirs):
    from ..perception.faces import FaceRecogniser
    return FaceRecogniser.from_config(config, extra_dirs=extra_dirs)


def _enrol_sim_faces(sim_dir, photos: Mapping[str, Any], encoder) -> None:
    """One photo per person in ``sim_dir`` (kept between runs: encodings are cached there)."""
    import tempfile
    from pathlib import Path

    import cv2

    from ..perception.face_store import FaceStore
    store = FaceStore(sim_dir)
    have = store.people()
    with tempfile.TemporaryDirectory(prefix="fetchd-sim-faces-") as tmp:
        for name, rgb in sorted(photos.items()):
            if have.get(name):
                continue
            path = Path(tmp) / f"{name}.png"
            if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
                raise OSError(f"could not write {path}")
            store.enrol(name, path, encoder, largest=True)
