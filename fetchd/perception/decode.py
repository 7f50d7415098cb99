"""Decode a YOLOv8 detection head: 1×(4+C)×A raw output → boxes, scores, classes.

The head already applies the sigmoid to the class scores and the DFL to the
boxes, so each anchor column holds ``cx, cy, w, h`` in network-input pixels
followed by C class probabilities; YOLOv8 has no separate objectness. The
steps mirror Ultralytics' ``non_max_suppression`` (candidate when the best
class score is strictly above the threshold, best class per anchor, xywh →
xyxy in float32, at most ``max_candidates`` by score into NMS, at most
``max_det`` out) so that the same model gives the same boxes.

The threshold is applied before anything is transposed or copied: the max
over the class rows of a C×A C-contiguous array is one streaming pass, and
only the few surviving columns are gathered, which keeps decode far below a
millisecond instead of transposing all 8400×84 values first.
"""

from __future__ import annotations

import numpy as np

from .nms import nms

MAX_CANDIDATES = 30000   # Ultralytics' max_nms


def decode(output: np.ndarray, conf_threshold: float, iou_threshold: float,
           max_det: int = 300) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(boxes N×4 xyxy float32, scores N float32, class_ids N int)`` after NMS.

    ``output`` is the raw head output of one image, shape 1×(4+C)×A or (4+C)×A.
    Boxes are in network-input pixels; map them back with the letterbox info.
    """
    pred = output[0] if output.ndim == 3 else output
    if pred.ndim != 2 or pred.shape[0] <= 4:
        raise ValueError(f"expected a (4+classes)×anchors head output, got shape {output.shape}")
    cls_scores = pred[4:]
    best = cls_scores.max(axis=0)
    cand = np.flatnonzero(best > conf_threshold)
    if cand.size == 0:
        return (np.zeros((0, 4), np.float32), np.zeros((0,), np.float32), np.zeros((0,), np.intp))
    scores = best[cand]
    if cand.size > MAX_CANDIDATES:
        top = np.argsort(-scores, kind="stable")[:MAX_CANDIDATES]
        cand, scores = cand[top], scores[top]
    class_ids = cls_scores[:, cand].argmax(axis=0)
    xywh = pred[:4, cand].T.astype(np.float32, copy=False)
    half = xywh[:, 2:] / 2
    boxes = np.concatenate((xywh[:, :2] - half, xywh[:, :2] + half), axis=1)
    keep = nms(boxes, scores, iou_threshold, class_ids=class_ids, max_keep=max_det)
    return boxes[keep], scores[keep].astype(np.float32), class_ids[keep]
