"""The ``sim_groundtruth`` detector for frames that came over the RealSense wire.

Why: with no YOLO model configured, the simulator lends perception its
ground-truth boxes (stated loudly in the logs and status, as on the ``sim``
driver). Those boxes come from the segmentation mask of the render a frame
was made from, which the sim camera files under its own frame number; a
frame read through the RealSense driver has the driver's number instead.
The capture stamp survives the wire (the driver maps the device clock back
onto the daemon's, and the hand-over holds sim time at capture, see
:mod:`.sim_source`), so the frame is matched to its render by stamp.
"""

from __future__ import annotations

import dataclasses

from ..sim_driver.groundtruth_detector import SimGroundTruthDetector
from .sim_source import SimFrameSource


class HilGroundTruthDetector(SimGroundTruthDetector):
    """Boxes from the sim's segmentation of the render each wire frame was made from."""

    def __init__(self, source: SimFrameSource, conf_threshold: float = 0.25) -> None:
        super().__init__(source.camera, conf_threshold)
        self.source = source

    def boxes(self, frame):
        seq = self.source.seq_at(frame.stamp)
        if seq is None:
            raise ValueError(f"sim_groundtruth over the wire: no sim render within half a frame period "
                             f"of the frame captured at t={frame.stamp:.3f}")
        return super().boxes(dataclasses.replace(frame, seq=seq))
