"""Letterboxing exactly as Ultralytics does it, and the inverse mapping of boxes.

A detector fed pixels that differ from the ones its exporter's own predictor
would feed it gives different boxes and confidences, and the agreement test
against ``ultralytics.YOLO(...).predict`` would fail for reasons that look like
model bugs. So this module reproduces ``ultralytics.data.augment.LetterBox``
with ``auto=False, scale_fill=False, scaleup=True, center=True`` (what its
predictor uses for a static-shape ONNX model) down to the rounding:

* scale ``r = min(H_new / h, W_new / w)``;
* unpadded size ``(max(round(w * r), 1), max(round(h * r), 1))`` with
  Python's ``round`` (banker's rounding on exact halves, like theirs);
* padding split in two halves with ``round(d - 0.1)`` before and
  ``round(d + 0.1)`` after, so an odd padding puts the extra pixel after;
* ``cv2.resize`` with ``INTER_LINEAR``, skipped when the size is unchanged;
* constant border of 114 on every channel.

The inverse (:meth:`LetterboxInfo.to_original`) mirrors
``ultralytics.utils.ops.scale_boxes`` (8.4) with ``padding=True``: it recomputes
the left/top pad from the two shapes with the same rounding, divides x and y
by the scale actually applied on each axis (``round(w * r) / w`` and
``round(h * r) / h``, which differ from ``r`` by the rounding of the resized
size), then clips to the original image.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

PAD_VALUE = 114


@dataclass(frozen=True)
class LetterboxInfo:
    """How an original image was mapped into the network input.

    ``gain`` is the scale applied, ``pad_left``/``pad_top`` the border added
    before the image, ``input_shape`` the network's (height, width) and
    ``original_shape`` the source image's (height, width).
    """

    original_shape: tuple[int, int]
    input_shape: tuple[int, int]
    gain: float
    pad_left: int
    pad_top: int

    def to_original(self, boxes: np.ndarray) -> np.ndarray:
        """Map N×4 ``x1, y1, x2, y2`` boxes from input pixels to original pixels (clipped).

        Works in float32 on a copy, with the per-axis gains and the pad that
        Ultralytics' ``scale_boxes`` derives from the two shapes.
        """
        h0, w0 = self.original_shape
        _, (new_w, new_h), (top, _, left, _) = letterbox_geometry(self.original_shape, self.input_shape)
        gain_x, gain_y = new_w / w0, new_h / h0
        out = np.array(boxes, dtype=np.float32, copy=True).reshape(-1, 4)
        out[:, [0, 2]] -= left
        out[:, [1, 3]] -= top
        out[:, [0, 2]] /= gain_x
        out[:, [1, 3]] /= gain_y
        out[:, [0, 2]] = out[:, [0, 2]].clip(0, w0)
        out[:, [1, 3]] = out[:, [1, 3]].clip(0, h0)
        return out

    def to_input(self, boxes: np.ndarray) -> np.ndarray:
        """Map N×4 boxes from original pixels into input pixels (the forward mapping)."""
        h0, w0 = self.original_shape
        _, (new_w, new_h), _ = letterbox_geometry(self.original_shape, self.input_shape)
        out = np.array(boxes, dtype=np.float64, copy=True).reshape(-1, 4)
        out[:, [0, 2]] *= new_w / w0
        out[:, [1, 3]] *= new_h / h0
        out[:, [0, 2]] += self.pad_left
        out[:, [1, 3]] += self.pad_top
        return out


def letterbox_geometry(original_shape: tuple[int, int],
                       input_shape: tuple[int, int]) -> tuple[float, tuple[int, int], tuple[int, int, int, int]]:
    """Scale, unpadded (w, h) and (top, bottom, left, right) padding, as LetterBox computes them."""
    h0, w0 = int(original_shape[0]), int(original_shape[1])
    h1, w1 = int(input_shape[0]), int(input_shape[1])
    if h0 <= 0 or w0 <= 0:
        raise ValueError(f"cannot letterbox an empty image of shape {original_shape}")
    r = min(h1 / h0, w1 / w0)
    new_w, new_h = max(int(round(w0 * r)), 1), max(int(round(h0 * r)), 1)
    dw, dh = (w1 - new_w) / 2, (h1 - new_h) / 2
    top, bottom = int(round(dh - 0.1)), int(round(dh + 0.1))
    left, right = int(round(dw - 0.1)), int(round(dw + 0.1))
    return r, (new_w, new_h), (top, bottom, left, right)


def letterbox(image: np.ndarray, input_shape: tuple[int, int]) -> tuple[np.ndarray, LetterboxInfo]:
    """Resize ``image`` (H×W×C uint8, any channel order) into ``input_shape`` keeping aspect.

    Returns the padded image (same channel order) and the :class:`LetterboxInfo`
    needed to map boxes back.
    """
    if image.ndim != 3:
        raise ValueError(f"expected an H×W×C image, got shape {image.shape}")
    h0, w0 = image.shape[:2]
    r, (new_w, new_h), (top, bottom, left, right) = letterbox_geometry((h0, w0), input_shape)
    if (w0, h0) != (new_w, new_h):
        image = cv2.resize(image, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
    out = cv2.copyMakeBorder(image, top, bottom, left, right, cv2.BORDER_CONSTANT,
                             value=(PAD_VALUE,) * image.shape[2])
    info = LetterboxInfo(original_shape=(h0, w0), input_shape=(int(input_shape[0]), int(input_shape[1])),
                         gain=r, pad_left=left, pad_top=top)
    return out, info
