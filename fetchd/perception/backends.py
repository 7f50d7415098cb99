"""Choosing the object detector from config: the YOLO model, or the simulator's ground truth.

``perception.detector = "yolo"`` runs the ONNX model at ``perception.model``;
``"sim_groundtruth"`` takes boxes from the simulator instead, for mission tests
that should not depend on a network's recall (and run much faster). Both give
the same :class:`DetectionResult`, so nothing downstream knows which one ran;
only ``describe()`` (and so the logs and ``status``) says it, because a result
obtained on ground truth must never be mistaken for one obtained on vision.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from ..errors import ConfigError
from .coco import COCO_NAMES
from .results import Detection, DetectionResult, Timing

GroundTruthSource = Callable[[Any], Iterable[Detection]]


class GroundTruthDetector:
    """Detections handed over by the simulator for each frame, filtered like the model's.

    ``source(frame)`` returns the visible objects of that frame as
    :class:`Detection` objects (confidence 1.0 unless the simulator models
    something else). The confidence threshold still applies and the class names
    must be known, so a scene that names an object the model could not detect
    fails loudly instead of letting a test pass on an impossible target.
    """

    backend = "sim_groundtruth"

    def __init__(self, source: GroundTruthSource, conf_threshold: float = 0.25,
                 names: tuple[str, ...] = COCO_NAMES):
        if not callable(source):
            raise TypeError("source must be a callable frame -> iterable of Detection")
        self.source = source
        self.conf_threshold = float(conf_threshold)
        self.names = tuple(names)
        self._ids = {n: i for i, n in enumerate(self.names)}

    def detect(self, frame: Any, *, conf_threshold: float | None = None, **_ignored) -> DetectionResult:
        """The source's detections for ``frame`` above the threshold, highest confidence first."""
        conf = self.conf_threshold if conf_threshold is None else float(conf_threshold)
        t0 = time.perf_counter()
        dets = []
        for d in self.source(frame):
            if d.class_name not in self._ids:
                raise ValueError(f"ground truth names {d.class_name!r}, which is not a detector class")
            if d.confidence > conf:
                dets.append(d)
        dets.sort(key=lambda d: -d.confidence)
        t1 = time.perf_counter()
        image = getattr(frame, "color", frame)
        shape = tuple(int(v) for v in np.shape(image)[:2]) if np.ndim(image) >= 2 else (0, 0)
        return DetectionResult(detections=tuple(dets), timing=Timing(0.0, (t1 - t0) * 1000.0, 0.0),
                               image_shape=shape)

    def describe(self) -> dict:
        return {"backend": self.backend, "model": None, "classes": len(self.names),
                "conf_threshold": self.conf_threshold,
                "note": "detections are the simulator's ground truth, not vision"}


def make_detector(cfg: Mapping[str, Any], groundtruth: GroundTruthSource | None = None):
    """The detector ``cfg["perception"]`` asks for.

    ``yolo`` loads ``perception.model`` (a :class:`ModelError` if it is missing
    or broken); ``sim_groundtruth`` needs the simulator's ``groundtruth`` source
    and is refused without one, since outside the simulator there is no truth
    to hand over.
    """
    sec = cfg.get("perception", cfg)
    backend = sec.get("detector", "yolo")
    if backend == "yolo":
        from .detector import DetectorSettings, YoloDetector
        return YoloDetector(sec.get("model", ""), DetectorSettings.from_config(sec))
    if backend == "sim_groundtruth":
        if groundtruth is None:
            raise ConfigError("perception.detector = 'sim_groundtruth' works only with the simulator "
                              "(drivers = 'sim'), which supplies the ground truth; on other drivers set "
                              "perception.detector = 'yolo' and perception.model to an .onnx file")
        return GroundTruthDetector(groundtruth, conf_threshold=float(sec.get("conf_threshold", 0.25)))
    raise ConfigError(f"perception.detector = {backend!r}: must be one of: 'yolo', 'sim_groundtruth'")
