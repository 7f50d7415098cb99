"""Matching fetchd's detections against Ultralytics' for the agreement test and the benchmark.

The issue's acceptance rule: every box matched at IoU >= 0.98 with the same
class and a confidence within 0.02, in both directions (no box missing, none
extra). Matching is greedy by IoU within a class, which is unambiguous here
because NMS has already separated same-class boxes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fetchd.perception.nms import box_iou

MIN_IOU = 0.98
MAX_CONF_DIFF = 0.02


@dataclass
class Agreement:
    """How two sets of detections compare: counts, worst IoU, worst confidence and corner gaps."""

    n_ours: int
    n_theirs: int
    matched: int
    min_iou: float
    max_conf_diff: float
    max_corner_px: float
    problems: list[str]

    @property
    def ok(self) -> bool:
        return not self.problems

    def summary(self) -> str:
        return (f"fetchd {self.n_ours} vs ultralytics {self.n_theirs} boxes, {self.matched} matched, "
                f"min IoU {self.min_iou:.6f}, max |Δconf| {self.max_conf_diff:.2e}, "
                f"max corner gap {self.max_corner_px:.4f} px")


def compare(ours: list[tuple[int, float, tuple]], theirs: list[tuple[int, float, tuple]]) -> Agreement:
    """Compare lists of ``(class_id, confidence, (x1, y1, x2, y2))``."""
    problems: list[str] = []
    used: set[int] = set()
    min_iou, max_dc, max_px = 1.0, 0.0, 0.0
    for cls, conf, box in theirs:
        cands = [i for i, o in enumerate(ours) if o[0] == cls and i not in used]
        if not cands:
            problems.append(f"ultralytics box class {cls} conf {conf:.4f} {np.round(box, 1)} has no fetchd match")
            min_iou = 0.0
            continue
        ious = box_iou(np.asarray(box), np.array([ours[i][2] for i in cands]))
        j = int(np.argmax(ious))
        i = cands[j]
        used.add(i)
        iou, dc = float(ious[j]), abs(ours[i][1] - conf)
        px = float(np.max(np.abs(np.asarray(ours[i][2]) - np.asarray(box))))
        min_iou, max_dc, max_px = min(min_iou, iou), max(max_dc, dc), max(max_px, px)
        if iou < MIN_IOU:
            problems.append(f"class {cls} conf {conf:.4f}: best IoU {iou:.4f} < {MIN_IOU}")
        if dc > MAX_CONF_DIFF:
            problems.append(f"class {cls}: confidence {ours[i][1]:.4f} vs {conf:.4f}")
    for i, o in enumerate(ours):
        if i not in used:
            problems.append(f"fetchd box class {o[0]} conf {o[1]:.4f} {np.round(o[2], 1)} not in ultralytics'")
    return Agreement(len(ours), len(theirs), len(used), min_iou, max_dc, max_px, problems)


def from_fetchd(result) -> list[tuple[int, float, tuple]]:
    return [(d.class_id, d.confidence, d.box) for d in result]


def from_ultralytics(result) -> list[tuple[int, float, tuple]]:
    b = result.boxes
    return [(int(c), float(s), tuple(float(v) for v in xyxy))
            for c, s, xyxy in zip(b.cls.cpu().numpy(), b.conf.cpu().numpy(), b.xyxy.cpu().numpy())]
