"""Decoding of the YOLOv8 head and per-class NMS, on synthetic tensors with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from fetchd.perception.decode import decode
from fetchd.perception.nms import box_iou, nms


def _reference_nms(boxes, scores, thr, classes=None):
    """Textbook greedy NMS, one pair at a time."""
    order = sorted(range(len(scores)), key=lambda i: -scores[i])
    keep, dead = [], set()
    for a in order:
        if a in dead:
            continue
        keep.append(a)
        for b in order:
            if b in dead or b == a or b in keep:
                continue
            if classes is not None and classes[a] != classes[b]:
                continue
            if box_iou(boxes[a], boxes[b][None])[0] > thr:
                dead.add(b)
    return keep


def test_iou_basics():
    assert box_iou([0, 0, 10, 10], np.array([[0, 0, 10, 10]]))[0] == 1.0
    assert box_iou([0, 0, 10, 10], np.array([[5, 0, 15, 10]]))[0] == pytest.approx(50 / 150)
    assert box_iou([0, 0, 10, 10], np.array([[20, 20, 30, 30]]))[0] == 0.0
    assert box_iou([0, 0, 0, 0], np.array([[0, 0, 0, 0]]))[0] == 0.0


def test_same_class_overlap_is_suppressed_other_class_is_not():
    boxes = np.array([[0, 0, 10, 10], [1, 0, 11, 10], [0, 0, 10, 10], [50, 50, 60, 60]], float)
    scores = np.array([0.9, 0.8, 0.7, 0.6])
    classes = np.array([0, 0, 1, 0])
    assert nms(boxes, scores, 0.45, classes).tolist() == [0, 2, 3]
    assert nms(boxes, scores, 0.45).tolist() == [0, 3]                   # class-agnostic


def test_threshold_is_strict():
    boxes = np.array([[0, 0, 10, 10], [5, 0, 15, 10]], float)            # IoU exactly 1/3
    scores = np.array([0.9, 0.8])
    assert nms(boxes, scores, 1 / 3 + 1e-9).tolist() == [0, 1]
    assert nms(boxes, scores, 1 / 3 - 1e-9).tolist() == [0]


def test_equal_scores_keep_the_earlier_box():
    boxes = np.array([[0, 0, 10, 10], [0, 0, 10, 10]], float)
    assert nms(boxes, np.array([0.5, 0.5]), 0.45).tolist() == [0]


@pytest.mark.parametrize("seed", range(5))
def test_matches_the_textbook_algorithm(seed):
    rng = np.random.default_rng(seed)
    n = 200
    xy = rng.uniform(0, 200, (n, 2))
    boxes = np.concatenate([xy, xy + rng.uniform(5, 60, (n, 2))], 1)
    scores = rng.uniform(0, 1, n)
    classes = rng.integers(0, 3, n)
    assert nms(boxes, scores, 0.45, classes).tolist() == _reference_nms(boxes, scores, 0.45, classes)
    assert nms(boxes, scores, 0.45, classes, max_keep=5).tolist() == \
        _reference_nms(boxes, scores, 0.45, classes)[:5]


def _head(anchors):
    """A 1×(4+3)×A head output from (cx, cy, w, h, scores...) tuples."""
    return np.array(anchors, np.float32).T[None]


def test_decode_picks_best_class_filters_and_converts_boxes():
    out = _head([
        (100, 100, 20, 40, 0.9, 0.1, 0.0),      # class 0, kept
        (102, 100, 20, 40, 0.8, 0.0, 0.0),      # class 0, overlaps the first: suppressed
        (100, 100, 20, 40, 0.0, 0.0, 0.7),      # class 2, same place: kept (per-class NMS)
        (300, 300, 10, 10, 0.25, 0.0, 0.0),     # exactly at the threshold: not a candidate
        (400, 400, 10, 10, 0.1, 0.3, 0.2),      # class 1 at 0.3
    ])
    boxes, scores, classes = decode(out, 0.25, 0.45)
    assert classes.tolist() == [0, 2, 1]
    assert scores.tolist() == pytest.approx([0.9, 0.7, 0.3])
    assert boxes[0].tolist() == [90, 80, 110, 120]
    assert boxes[2].tolist() == [395, 395, 405, 405]


def test_decode_with_nothing_above_threshold():
    boxes, scores, classes = decode(_head([(1, 1, 1, 1, 0.1, 0.1, 0.1)]), 0.25, 0.45)
    assert boxes.shape == (0, 4) and scores.shape == (0,) and classes.shape == (0,)


def test_decode_caps_the_detections():
    anchors = [(20 * i + 10, 10, 5, 5, 0.5 + i * 0.001, 0, 0) for i in range(50)]
    boxes, scores, _ = decode(_head(anchors), 0.25, 0.45, max_det=7)
    assert len(boxes) == 7 and scores[0] == pytest.approx(0.549)


def test_decode_refuses_a_wrong_shape():
    with pytest.raises(ValueError, match="anchors"):
        decode(np.zeros((1, 4, 10), np.float32), 0.25, 0.45)
