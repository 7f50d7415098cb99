"""What a detector returns: detections in image pixels and where the time went.

Kept apart from the detector so that code which only consumes detections (the
mission, the socket server, the simulator's ground-truth backend) need not
import onnxruntime.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Detection:
    """One detected object: class, confidence in [0, 1], box corners in image pixels.

    The box is ``x1, y1`` (top-left) to ``x2, y2`` (bottom-right) in the pixel
    grid of the image passed to the detector, clipped to it.
    """

    class_name: str
    class_id: int
    confidence: float
    x1: float
    y1: float
    x2: float
    y2: float

    @property
    def box(self) -> tuple[float, float, float, float]:
        return (self.x1, self.y1, self.x2, self.y2)

    @property
    def center(self) -> tuple[float, float]:
        return ((self.x1 + self.x2) / 2.0, (self.y1 + self.y2) / 2.0)

    @property
    def width(self) -> float:
        return self.x2 - self.x1

    @property
    def height(self) -> float:
        return self.y2 - self.y1

    def to_dict(self) -> dict:
        """The JSON form used by ``fetchd detect --json`` and socket notifications."""
        return {"class": self.class_name, "class_id": self.class_id,
                "confidence": round(self.confidence, 4),
                "box": [round(v, 2) for v in self.box]}


@dataclass(frozen=True)
class Timing:
    """Milliseconds spent in one ``detect`` call, split by stage."""

    preprocess_ms: float = 0.0
    inference_ms: float = 0.0
    postprocess_ms: float = 0.0

    @property
    def total_ms(self) -> float:
        return self.preprocess_ms + self.inference_ms + self.postprocess_ms

    def to_dict(self) -> dict:
        return {"preprocess_ms": self.preprocess_ms, "inference_ms": self.inference_ms,
                "postprocess_ms": self.postprocess_ms, "total_ms": self.total_ms}


@dataclass(frozen=True)
class DetectionResult:
    """The detections of one image, highest confidence first, with the call's timing."""

    detections: tuple[Detection, ...]
    timing: Timing
    image_shape: tuple[int, int]          # (height, width) of the input image

    def __iter__(self):
        return iter(self.detections)

    def __len__(self) -> int:
        return len(self.detections)

    def of_class(self, name: str) -> tuple[Detection, ...]:
        return tuple(d for d in self.detections if d.class_name == name)
