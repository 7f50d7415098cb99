"""The 80 COCO class names, in the index order every COCO-trained YOLO uses.

Used only as a fallback: a model exported by Ultralytics carries its own names
in the ONNX metadata and those always win. A model without metadata (an export
made by hand, or by another tool) is assumed to be a COCO model when it has 80
classes, because that is what nearly every stock YOLO checkpoint is; for any
other class count there is no safe guess, and the detector names the classes
``class_<id>`` instead.
"""

from __future__ import annotations

COCO_NAMES: tuple[str, ...] = (
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck", "boat",
    "traffic light", "fire hydrant", "stop sign", "parking meter", "bench", "bird", "cat", "dog",
    "horse", "sheep", "cow", "elephant", "bear", "zebra", "giraffe", "backpack", "umbrella",
    "handbag", "tie", "suitcase", "frisbee", "skis", "snowboard", "sports ball", "kite",
    "baseball bat", "baseball glove", "skateboard", "surfboard", "tennis racket", "bottle",
    "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple", "sandwich",
    "orange", "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "chair", "couch",
    "potted plant", "bed", "dining table", "toilet", "tv", "laptop", "mouse", "remote",
    "keyboard", "cell phone", "microwave", "oven", "toaster", "sink", "refrigerator", "book",
    "clock", "vase", "scissors", "teddy bear", "hair drier", "toothbrush",
)

assert len(COCO_NAMES) == 80


def fallback_names(num_classes: int) -> tuple[str, ...]:
    """Names for a model that carries none: COCO for 80 classes, ``class_<i>`` otherwise."""
    if num_classes == len(COCO_NAMES):
        return COCO_NAMES
    return tuple(f"class_{i}" for i in range(num_classes))
