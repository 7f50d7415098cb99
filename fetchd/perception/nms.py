"""Greedy non-maximum suppression, per class, in numpy.

Why not ``cv2.dnn.NMSBoxesBatched``: it takes ``(x, y, w, h)`` boxes, filters
scores with its own threshold and, like Ultralytics, separates the classes by
shifting each class's boxes by a large offset, which in float32 costs about
0.06 px of precision at COCO's 80 classes. Here the IoU is computed on the
original coordinates in float64 and only boxes of the same class can suppress
each other, which is the definition per-class NMS approximates; it matches
``torchvision.ops.nms`` semantics (a box is dropped when its IoU with a kept,
higher-scoring box is strictly greater than the threshold; ties in score keep
the earlier index). Each kept box costs one vectorised pass over the
remaining candidates, so the cost is O(kept × candidates), a few hundred
microseconds at the usual confidence thresholds.
"""

from __future__ import annotations

import numpy as np


def box_iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """IoU of one ``x1, y1, x2, y2`` box against N boxes (0 where the union is empty)."""
    box = np.asarray(box, dtype=np.float64)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    iw = (np.minimum(box[2], boxes[:, 2]) - np.maximum(box[0], boxes[:, 0])).clip(0)
    ih = (np.minimum(box[3], boxes[:, 3]) - np.maximum(box[1], boxes[:, 1])).clip(0)
    inter = iw * ih
    area_a = max(box[2] - box[0], 0.0) * max(box[3] - box[1], 0.0)
    area_b = (boxes[:, 2] - boxes[:, 0]).clip(0) * (boxes[:, 3] - boxes[:, 1]).clip(0)
    union = area_a + area_b - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
    return iou


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float,
        class_ids: np.ndarray | None = None, max_keep: int | None = None) -> np.ndarray:
    """Indices of the boxes kept, highest score first.

    ``boxes`` is N×4 ``x1, y1, x2, y2``; with ``class_ids`` a box only suppresses
    boxes of its own class (per-class NMS), without it every box competes
    (class-agnostic). ``max_keep`` stops once that many boxes are kept.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    scores = np.asarray(scores).reshape(-1)
    if boxes.shape[0] != scores.shape[0]:
        raise ValueError(f"{boxes.shape[0]} boxes but {scores.shape[0]} scores")
    if class_ids is not None:
        class_ids = np.asarray(class_ids).reshape(-1)
        if class_ids.shape[0] != scores.shape[0]:
            raise ValueError(f"{scores.shape[0]} scores but {class_ids.shape[0]} class ids")
    order = np.argsort(-scores, kind="stable")
    keep: list[int] = []
    limit = boxes.shape[0] if max_keep is None else max_keep
    while order.size and len(keep) < limit:
        i = int(order[0])
        keep.append(i)
        rest = order[1:]
        if not rest.size:
            break
        drop = box_iou(boxes[i], boxes[rest]) > iou_threshold
        if class_ids is not None:
            drop &= class_ids[rest] == class_ids[i]
        order = rest[~drop]
    return np.asarray(keep, dtype=np.intp)
