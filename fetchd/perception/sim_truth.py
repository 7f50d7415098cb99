"""Ground-truth boxes from a simulator's segmentation image, for the ``sim_groundtruth`` backend.

A renderer such as pybullet's ``getCameraImage`` returns, with the colour and
depth, a per-pixel id of the body seen there. The box of every object the
camera can actually see follows from that mask: occluded parts are not in it,
so an object hidden behind a wall yields no detection, just as a real detector
would not see it, and a half-hidden one yields the box of its visible part.
This module is pure numpy and knows nothing of the simulator: the sim driver
passes the mask and the id → class mapping.
"""

from __future__ import annotations

from typing import Iterable, Mapping

import numpy as np

from .coco import COCO_NAMES
from .results import Detection

PYBULLET_OBJECT_MASK = (1 << 24) - 1   # low 24 bits: body id, with ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX


def boxes_from_segmentation(seg: np.ndarray, classes: Mapping[int, str],
                            names: Iterable[str] = COCO_NAMES, min_pixels: int = 20,
                            body_id_mask: int | None = None) -> list[Detection]:
    """One :class:`Detection` (confidence 1.0) per listed body visible in ``seg``.

    ``seg`` is an H×W integer array of body ids (negative: background);
    ``classes`` maps the ids of the detectable bodies to class names (others,
    like walls and the robot itself, are left out of it). A body with fewer than
    ``min_pixels`` visible pixels is not reported, as a real detector would miss
    it too. Boxes use pixel edges: a body covering columns 10..19 spans x 10 to 20.
    ``body_id_mask`` strips link bits (pybullet's object-and-link mode) first.
    """
    seg = np.asarray(seg)
    if seg.ndim != 2:
        raise ValueError(f"expected an H×W segmentation image, got shape {seg.shape}")
    if body_id_mask is not None:
        seg = np.where(seg >= 0, seg & body_id_mask, seg)
    ids = {n: i for i, n in enumerate(names)}
    out: list[Detection] = []
    for body, cls in classes.items():
        if cls not in ids:
            raise ValueError(f"body {body} is labelled {cls!r}, which is not a detector class")
        mask = seg == body
        count = int(np.count_nonzero(mask))
        if count < max(1, min_pixels):
            continue
        rows = np.flatnonzero(mask.any(axis=1))
        cols = np.flatnonzero(mask.any(axis=0))
        out.append(Detection(class_name=cls, class_id=ids[cls], confidence=1.0,
                             x1=float(cols[0]), y1=float(rows[0]),
                             x2=float(cols[-1] + 1), y2=float(rows[-1] + 1)))
    return out
