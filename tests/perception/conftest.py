"""Fixtures for the perception tests: the shared model and photos.

``../shared`` (beside the repository) holds the int8 YOLOv8n COCO model and the
Ultralytics sample photos. The repository must not copy them, so a test that
needs one skips, naming the missing path, where the file is absent.
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared"
MODEL = SHARED / "models" / "yolov8n_coco_int8.onnx"
BUS = SHARED / "images" / "bus.jpg"
ZIDANE = SHARED / "images" / "zidane.jpg"


def _need(path: Path) -> Path:
    if not path.is_file():
        pytest.skip(f"{path} is absent (shared test asset; the repository does not ship it)")
    return path


@pytest.fixture(scope="session")
def model_path() -> Path:
    return _need(MODEL)


@pytest.fixture(scope="session")
def bus_path() -> Path:
    return _need(BUS)


@pytest.fixture(scope="session")
def zidane_path() -> Path:
    return _need(ZIDANE)


@pytest.fixture(scope="session")
def detector(model_path):
    from fetchd.perception.detector import DetectorSettings, YoloDetector
    return YoloDetector(model_path, DetectorSettings(conf_threshold=0.25, iou_threshold=0.45, threads=2))


@pytest.fixture(scope="session")
def bus_bgr(bus_path):
    import cv2
    img = cv2.imread(str(bus_path))
    assert img is not None, f"OpenCV cannot read {bus_path}"
    return img
