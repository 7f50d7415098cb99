"""Choosing and starting the perception worker when the daemon starts.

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
from ..events import EventBus
from ..perception.backends import make_detector
from ..perception.pose_buffer import PoseBuffer
from ..perception.worker import PerceptionWorker

log = logging.getLogger(__name__)


def start_perception(config: Mapping[str, Any], drivers: DriverSet, poses: PoseBuffer,
                     events: EventBus) -> PerceptionWorker:
    sec = config["perception"]
    provider = drivers.providers[drivers.choice["camera"]]
    groundtruth = getattr(provider, "groundtruth_source", None)
    cfg = config
    if sec["detector"] == "yolo" and not sec["model"]:
        if groundtruth is None:
            log.warning("object detection is off: perception.model is empty "
                        "(get a model with `fetchd model export` and set perception.model); "
                        "camera frames still feed the map")
            worker = PerceptionWorker(config, drivers["camera"], None, poses, events, drivers.clock)
            worker.start()
            return worker
        log.warning("NO YOLO MODEL CONFIGURED (perception.model is empty): using the simulator's "
                    "GROUND-TRUTH detector instead of vision; set perception.model to an .onnx file "
                    "to run the real detector")
        cfg = copy.deepcopy(dict(config))
        cfg["perception"]["detector"] = "sim_groundtruth"
    detector = make_detector(cfg, groundtruth() if (groundtruth is not None and
                                                    cfg["perception"]["detector"] == "sim_groundtruth")
                             else None)
    log.info("perception: %s", detector.describe())
    worker = PerceptionWorker(cfg, drivers["camera"], detector, poses, events, drivers.clock)
    worker.start()
    return worker
