"""fetchd's detector against Ultralytics' own predictor on the same ONNX file and photos.

Runs only where ultralytics (and so torch) is installed: the export
environment ``.venv-export`` (see ``bench/detector_latency.py`` for how it is
built), never the daemon's. The issue's rule is every box matched at IoU >=
0.98, same class, confidence within 0.02; the summary lines printed with
``-s`` give the actual worst figures, which are far inside that.
"""

from __future__ import annotations

import os
import tempfile

import cv2
import numpy as np
import pytest

os.environ.setdefault("YOLO_OFFLINE", "1")
os.environ.setdefault("YOLO_CONFIG_DIR", tempfile.mkdtemp(prefix="yolo-config-"))
ultralytics = pytest.importorskip(
    "ultralytics", reason="ultralytics is not installed here; run this test with .venv-export/bin/python "
                          "(python3 -m venv .venv-export && .venv-export/bin/pip install torch torchvision "
                          "ultralytics onnx onnxruntime && .venv-export/bin/pip install -e . --no-deps)")

from fetchd.perception.detector import DetectorSettings, YoloDetector  # noqa: E402

from .agreement import compare, from_fetchd, from_ultralytics  # noqa: E402


@pytest.fixture(scope="module")
def ours(model_path):
    return YoloDetector(model_path, DetectorSettings(threads=2))


@pytest.fixture(scope="module")
def theirs(model_path):
    return ultralytics.YOLO(str(model_path), task="detect")


def _check(ours, theirs, image_bgr, conf, iou, label):
    mine = ours.detect(image_bgr, bgr=True, conf_threshold=conf, iou_threshold=iou)
    ref = theirs.predict(image_bgr, conf=conf, iou=iou, imgsz=640, verbose=False)[0]
    agreement = compare(from_fetchd(mine), from_ultralytics(ref))
    print(f"\n[agreement] {label} conf={conf} iou={iou}: {agreement.summary()}")
    assert agreement.ok, "\n".join(agreement.problems)
    return agreement


def test_bus_agrees_at_the_issue_thresholds(ours, theirs, bus_path):
    img = cv2.imread(str(bus_path))
    a = _check(ours, theirs, img, 0.25, 0.45, "bus.jpg")
    assert a.n_theirs == 5


def test_bus_agrees_when_given_the_file_path(ours, theirs, bus_path):
    """Ultralytics reading the file itself (its own loader), as `predict(path)` users do."""
    mine = ours.detect(cv2.imread(str(bus_path)), bgr=True)
    ref = theirs.predict(str(bus_path), conf=0.25, iou=0.45, verbose=False)[0]
    agreement = compare(from_fetchd(mine), from_ultralytics(ref))
    print(f"\n[agreement] bus.jpg via path: {agreement.summary()}")
    assert agreement.ok, "\n".join(agreement.problems)


def test_zidane_agrees(ours, theirs, zidane_path):
    _check(ours, theirs, cv2.imread(str(zidane_path)), 0.25, 0.45, "zidane.jpg")


@pytest.mark.parametrize("conf", [0.1, 0.05])
def test_low_thresholds_agree_on_many_boxes(ours, theirs, bus_path, zidane_path, conf):
    """Dozens of weak, overlapping boxes put NMS and the threshold edge to the test."""
    for p in (bus_path, zidane_path):
        _check(ours, theirs, cv2.imread(str(p)), conf, 0.45, f"{p.name}")


@pytest.mark.parametrize("size", [(333, 500), (479, 641), (720, 1280), (301, 640), (1000, 371)])
def test_odd_shapes_agree(ours, theirs, bus_path, size):
    """Resized copies whose letterbox needs odd padding and rounded scales."""
    h, w = size
    img = cv2.resize(cv2.imread(str(bus_path)), (w, h), interpolation=cv2.INTER_AREA)
    a = _check(ours, theirs, np.ascontiguousarray(img), 0.1, 0.45, f"bus resized to {w}x{h}")
    assert a.n_theirs > 0, "a comparison of two empty lists proves nothing; pick another size"


def test_iou_threshold_agrees(ours, theirs, bus_path):
    img = cv2.imread(str(bus_path))
    for iou in (0.3, 0.7):
        _check(ours, theirs, img, 0.1, iou, "bus.jpg")


@pytest.mark.parametrize("seed", range(3))
def test_nms_matches_ultralytics_class_offset_torchvision_nms(seed):
    """Our exact per-class NMS against what Ultralytics runs: torchvision NMS on class-offset boxes."""
    import torch
    import torchvision

    from fetchd.perception.nms import nms

    rng = np.random.default_rng(seed)
    n = 3000
    xy = rng.uniform(0, 600, (n, 2))
    boxes = np.concatenate([xy, xy + rng.uniform(4, 120, (n, 2))], 1).astype(np.float32)
    scores = rng.uniform(0.25, 1.0, n).astype(np.float32)
    classes = rng.integers(0, 80, n)
    theirs = torchvision.ops.nms(torch.from_numpy(boxes) + torch.from_numpy(classes[:, None] * 7680.0).float(),
                                 torch.from_numpy(scores), 0.45).numpy()
    ours = nms(boxes, scores, 0.45, class_ids=classes)
    assert ours.tolist() == theirs.tolist()
