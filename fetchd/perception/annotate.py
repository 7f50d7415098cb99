"""Drawing detections on a copy of an image, for ``fetchd detect --save``.

A person checking a model wants to see at a glance what it found, so every
box gets its class name and confidence, in a colour fixed per class (the same
class is the same colour in every picture).
"""

from __future__ import annotations

from typing import Iterable

import cv2
import numpy as np

from .results import Detection


def class_colour(class_id: int) -> tuple[int, int, int]:
    """A bright, stable BGR colour for a class id (golden-ratio hue steps)."""
    hue = int((class_id * 0.618033988749895 % 1.0) * 180)
    hsv = np.uint8([[[hue, 220, 255]]])
    b, g, r = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0]
    return int(b), int(g), int(r)


def draw_detections(image: np.ndarray, detections: Iterable[Detection]) -> np.ndarray:
    """Return a copy of ``image`` (BGR or RGB; colours follow the array's order) with boxes and labels."""
    out = image.copy()
    h, w = out.shape[:2]
    thick = max(1, round(min(h, w) / 300))
    scale = max(0.4, min(h, w) / 1000)
    for d in detections:
        colour = class_colour(d.class_id)
        p1 = (int(round(d.x1)), int(round(d.y1)))
        p2 = (int(round(d.x2)), int(round(d.y2)))
        cv2.rectangle(out, p1, p2, colour, thick, cv2.LINE_AA)
        label = f"{d.class_name} {d.confidence:.2f}"
        (tw, th), base = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
        y_top = p1[1] - th - base - 2 if p1[1] - th - base - 2 >= 0 else p1[1]
        x_left = max(0, min(p1[0], w - tw - 2))       # keep the label inside the picture
        cv2.rectangle(out, (x_left, y_top), (x_left + tw + 2, y_top + th + base + 2), colour, -1)
        cv2.putText(out, label, (x_left + 1, y_top + th + 1), cv2.FONT_HERSHEY_SIMPLEX, scale,
                    (0, 0, 0), thick, cv2.LINE_AA)
    return out
