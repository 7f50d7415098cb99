"""check_model and detect_image on the shared model; export's message without the extra."""

from __future__ import annotations

import importlib.util
import json

import cv2
import numpy as np
import pytest

from fetchd.errors import FetchdError
from fetchd.perception.coco import COCO_NAMES
from fetchd.perception.errors import ModelError
from fetchd.perception.model_tools import (ExportUnavailable, ImageError, check_model, detect_image,
                                           export_model)


def test_check_model_reports_size_classes_and_timing(model_path):
    c = check_model(model_path, threads=1, runs=2)
    assert c.input_shape == (640, 640)
    assert c.names == COCO_NAMES and c.names_from_metadata
    assert c.load_ms > 0 and c.inference_ms > 0 and c.runs == 2 and c.threads == 1
    text = c.format()
    assert "640x640" in text and "80 (from the model's metadata)" in text and "banana" in text
    d = c.to_dict()
    assert json.loads(json.dumps(d))["classes"] == 80


def test_check_model_on_a_corrupt_file(tmp_path):
    p = tmp_path / "bad.onnx"
    p.write_bytes(b"\x00" * 1000)
    with pytest.raises(ModelError, match="fetchd model export"):
        check_model(p)


def test_detect_image_and_its_json_form(model_path, bus_path):
    result = detect_image(bus_path, model_path, conf=0.25)
    rows = json.loads(json.dumps([d.to_dict() for d in result]))
    assert sorted(r["class"] for r in rows) == ["bus"] + ["person"] * 4
    for r in rows:
        assert set(r) >= {"class", "confidence", "box"} and len(r["box"]) == 4
        x1, y1, x2, y2 = r["box"]
        assert 0 <= x1 < x2 <= 810 and 0 <= y1 < y2 <= 1080


def test_detect_image_saves_an_annotated_copy(model_path, bus_path, tmp_path):
    out = tmp_path / "sub" / "bus_boxes.jpg"
    result = detect_image(bus_path, model_path, save=out)
    saved = cv2.imread(str(out))
    original = cv2.imread(str(bus_path))
    assert saved is not None and saved.shape == original.shape
    # Something was drawn along the bus box's top edge, and not everywhere.
    bus = result.of_class("bus")[0]
    y = int(round(bus.y1))
    row_diff = np.abs(saved[y, int(bus.x1) + 50:int(bus.x2) - 50].astype(int)
                      - original[y, int(bus.x1) + 50:int(bus.x2) - 50].astype(int)).mean()
    assert row_diff > 20
    assert np.abs(saved[1000:, 400:600].astype(int) - original[1000:, 400:600].astype(int)).mean() < 3


def test_detect_image_errors(model_path, tmp_path):
    with pytest.raises(ImageError, match="does not exist"):
        detect_image(tmp_path / "none.jpg", model_path)
    junk = tmp_path / "junk.jpg"
    junk.write_text("not a picture")
    with pytest.raises(ImageError, match="not a picture"):
        detect_image(junk, model_path)
    with pytest.raises(ModelError, match="does not exist"):
        detect_image(_a_picture(tmp_path), tmp_path / "none.onnx")


def _a_picture(tmp_path):
    p = tmp_path / "pic.png"
    cv2.imwrite(str(p), np.zeros((32, 32, 3), np.uint8))
    return p


def test_export_checks_the_weights_file_first(tmp_path):
    with pytest.raises(ModelError, match="does not exist.*never downloads"):
        export_model(tmp_path / "yolov8n.pt")


@pytest.mark.skipif(importlib.util.find_spec("ultralytics") is not None,
                    reason="ultralytics is installed here, so export is available (see test_export.py)")
def test_export_without_the_extra_says_what_to_install(tmp_path):
    w = tmp_path / "yolov8n.pt"
    w.write_bytes(b"not really weights")
    with pytest.raises(ExportUnavailable, match="install the export extra") as ei:
        export_model(w)
    assert isinstance(ei.value, FetchdError) and "fetchd[export]" in str(ei.value)
