"""Letterbox geometry as Ultralytics computes it, and the box round trip."""

from __future__ import annotations

import numpy as np
import pytest

from fetchd.perception.letterbox import PAD_VALUE, letterbox, letterbox_geometry


def _reference(shape, new_shape):
    """Ultralytics 8.4 LetterBox.get_params (auto=False, scaleup, centre), transcribed."""
    r = min(new_shape[0] / shape[0], new_shape[1] / shape[1])
    new_unpad = max(round(shape[1] * r), 1), max(round(shape[0] * r), 1)
    dw, dh = (new_shape[1] - new_unpad[0]) / 2, (new_shape[0] - new_unpad[1]) / 2
    return r, new_unpad, (round(dh - 0.1), round(dh + 0.1), round(dw - 0.1), round(dw + 0.1))


@pytest.mark.parametrize("shape", [(1080, 810), (810, 1080), (720, 1280), (480, 640), (640, 640),
                                   (333, 100), (100, 333), (21, 30), (1, 1000), (479, 641), (2, 3)])
@pytest.mark.parametrize("new_shape", [(640, 640), (480, 640), (320, 320)])
def test_geometry_matches_ultralytics(shape, new_shape):
    assert letterbox_geometry(shape, new_shape) == _reference(shape, new_shape)


def test_bus_geometry():
    r, (w, h), (top, bottom, left, right) = letterbox_geometry((1080, 810), (640, 640))
    assert r == pytest.approx(640 / 1080)
    assert (w, h) == (480, 640) and (top, bottom, left, right) == (0, 0, 80, 80)


def test_odd_padding_puts_the_extra_pixel_after():
    _, (w, h), (top, bottom, left, right) = letterbox_geometry((100, 333), (640, 640))
    assert w == 640 and h == 192
    _, (w, h), (top, bottom, left, right) = letterbox_geometry((101, 640), (640, 640))
    assert h == 101 and (top, bottom) == (269, 270)


@pytest.mark.parametrize("shape", [(1080, 810, 3), (480, 640, 3), (101, 640, 3), (20, 30, 3)])
def test_image_is_placed_in_the_padding(shape):
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, shape, dtype=np.uint8)
    out, info = letterbox(img, (640, 640))
    assert out.shape == (640, 640, 3) and out.dtype == np.uint8
    _, (w, h), (top, bottom, left, right) = letterbox_geometry(shape[:2], (640, 640))
    assert (info.pad_left, info.pad_top) == (left, top)
    assert top + h + bottom == 640 and left + w + right == 640
    mask = np.ones((640, 640), bool)
    mask[top:top + h, left:left + w] = False
    assert np.all(out[mask] == PAD_VALUE)
    if (w, h) == (shape[1], shape[0]):
        assert np.array_equal(out[top:top + h, left:left + w], img)


def test_small_images_are_scaled_up():
    out, info = letterbox(np.zeros((20, 30, 3), np.uint8), (640, 640))
    assert info.gain == pytest.approx(640 / 30)
    assert out.shape == (640, 640, 3)


@pytest.mark.parametrize("shape", [(1080, 810), (720, 1280), (101, 640), (333, 100), (21, 30)])
def test_box_round_trip(shape):
    rng = np.random.default_rng(1)
    h, w = shape
    x1 = rng.uniform(0, w * 0.8, 50)
    y1 = rng.uniform(0, h * 0.8, 50)
    boxes = np.stack([x1, y1, x1 + rng.uniform(1, w * 0.2, 50), y1 + rng.uniform(1, h * 0.2, 50)], 1)
    _, info = letterbox(np.zeros((h, w, 3), np.uint8), (640, 640))
    back = info.to_original(info.to_input(boxes))
    assert np.allclose(back, boxes, atol=1e-3 * max(h, w) / 640 + 1e-3)


def test_to_original_clips_to_the_image():
    _, info = letterbox(np.zeros((1080, 810, 3), np.uint8), (640, 640))
    out = info.to_original(np.array([[0.0, -5.0, 640.0, 700.0]]))
    assert out.tolist() == [[0.0, 0.0, 810.0, 1080.0]]


def test_non_image_is_refused():
    with pytest.raises(ValueError):
        letterbox(np.zeros((10, 10), np.uint8), (640, 640))
    with pytest.raises(ValueError, match="empty"):
        letterbox(np.zeros((0, 10, 3), np.uint8), (640, 640))
