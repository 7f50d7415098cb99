"""The ``sim_groundtruth`` detector: object boxes from the simulator's segmentation mask.

For runs without a YOLO model (and for mission tests that must not hinge on a
network's recall), the simulated camera keeps the body-id mask of each frame
it renders and this detector turns the visible bodies of the graspable COCO
classes (and people, as ``person``) into boxes with confidence 1.0. Occluded
parts are not in the mask, so a hidden object yields no box and a half-hidden
one the box of its visible part — as a real detector would see it.

It is ground truth, not vision: it logs a WARNING when it is created and
again every :data:`REMINDER_EVERY` frames, and ``describe()`` says so for
``status``, so no result obtained on it can be mistaken for one obtained on a
camera. Box maths is :func:`fetchd.perception.sim_truth.boxes_from_segmentation`.

Two ways to use it: ``SimGroundTruthDetector(camera).detect(frame)`` returns
plain dicts ``{class, class_id, confidence, box: [x1, y1, x2, y2]}``; its
:meth:`~SimGroundTruthDetector.source` is the ``groundtruth`` callable that
:func:`fetchd.perception.backends.make_detector` expects.
"""

from __future__ import annotations

import logging

from ..perception.results import Detection
from ..perception.sim_truth import boxes_from_segmentation
from .camera import SimCamera

log = logging.getLogger(__name__)

REMINDER_EVERY = 500
MIN_PIXELS = 20


class SimGroundTruthDetector:
    """Boxes of the visible labelled bodies in a frame rendered by ``camera``."""

    backend = "sim_groundtruth"

    def __init__(self, camera: SimCamera, min_pixels: int = MIN_PIXELS) -> None:
        self.camera = camera
        self.min_pixels = int(min_pixels)
        camera.keep_segmentation = True
        labels = camera.sim.world.labels
        self._classes: dict[int, str] = {}
        self._alias: dict[int, int] = {}
        canonical: dict[str, int] = {}
        for uid in sorted(labels):
            name, cls = labels[uid]
            if not cls:
                continue
            if name in canonical:            # a person's face plate is part of that person
                self._alias[uid] = canonical[name]
            else:
                canonical[name] = uid
                self._classes[uid] = cls
        self._calls = 0
        log.warning("sim_groundtruth detector in use: detections come from the simulator's "
                    "segmentation mask (GROUND TRUTH, not vision) for classes %s",
                    ", ".join(sorted(set(self._classes.values()))))

    def source(self, frame) -> list[Detection]:
        """The visible labelled bodies of ``frame`` as perception :class:`Detection` objects."""
        seg = self.camera.segmentation(frame.seq)
        if seg is None:
            raise ValueError(
                f"sim_groundtruth: no segmentation mask for frame seq {frame.seq}; the detector must "
                f"be created before the frame is rendered and see it within the last few frames")
        if self._alias:
            seg = seg.copy()
            for alias, uid in self._alias.items():
                seg[seg == alias] = uid
        self._calls += 1
        if self._calls % REMINDER_EVERY == 0:
            log.warning("sim_groundtruth detector: %d frames detected on GROUND TRUTH, not vision",
                        self._calls)
        dets = boxes_from_segmentation(seg, self._classes, min_pixels=self.min_pixels)
        return sorted(dets, key=lambda d: (d.class_name, d.x1))

    def detect(self, frame) -> list[dict]:
        """``[{class, class_id, confidence: 1.0, box: [x1, y1, x2, y2]}]`` for ``frame``."""
        return [d.to_dict() for d in self.source(frame)]

    def describe(self) -> dict:
        return {"backend": self.backend, "model": None,
                "classes": sorted(set(self._classes.values())),
                "note": "detections are the simulator's ground truth, not vision"}

