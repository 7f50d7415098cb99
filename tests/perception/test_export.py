"""Export to ONNX with ultralytics, offline, from an architecture file (random weights).

Runs only in the export environment (.venv-export), where ultralytics and torch
are installed; the daemon's environment skips it. The weights are built from
``yolov8n.yaml`` (no download), given the COCO names and saved as a ``.pt``,
which is then exported exactly as a user's trained weights would be.
"""

from __future__ import annotations

import os
import tempfile

import pytest

os.environ.setdefault("YOLO_OFFLINE", "1")
os.environ.setdefault("YOLO_CONFIG_DIR", tempfile.mkdtemp(prefix="yolo-config-"))
ultralytics = pytest.importorskip(
    "ultralytics", reason="ultralytics is not installed here; the export test runs in .venv-export "
                          "(pip install 'fetchd[export]')")
onnx = pytest.importorskip("onnx", reason="onnx is part of the export extra")

import numpy as np  # noqa: E402

from fetchd.perception.coco import COCO_NAMES  # noqa: E402
from fetchd.perception.detector import YoloDetector, names_for_model  # noqa: E402
from fetchd.perception.model_info import parse_names  # noqa: E402
from fetchd.perception.model_tools import check_model, export_model  # noqa: E402


# Ultralytics' exporter uses torch's TorchScript-based ONNX path, which warns about its own
# deprecation and about tracing; those are the exporter's business, not fetchd's.
pytestmark = [pytest.mark.filterwarnings("ignore::DeprecationWarning"),
              pytest.mark.filterwarnings("ignore:Converting a tensor to a Python boolean")]


@pytest.fixture(scope="module")
def offline_weights(tmp_path_factory):
    d = tmp_path_factory.mktemp("weights")
    model = ultralytics.YOLO("yolov8n.yaml")
    model.model.names = dict(enumerate(COCO_NAMES))
    path = d / "yolov8n_random.pt"
    model.save(str(path))
    return path


def test_export_writes_names_metadata_and_loads_in_fetchd(offline_weights, tmp_path):
    out = tmp_path / "exported" / "tiny.onnx"
    res = export_model(offline_weights, imgsz=320, out=out)
    assert res.path == out and out.is_file()
    assert res.imgsz == (320, 320) and res.names == COCO_NAMES and res.names_from_metadata
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert parse_names(meta["names"]) == COCO_NAMES
    det = YoloDetector(out)
    assert det.input_shape == (320, 320) and det.names == COCO_NAMES
    result = det.detect(np.full((480, 640, 3), 90, np.uint8))       # random weights: any answer, but runs
    assert all(0 <= d.class_id < 80 for d in result)
    assert names_for_model(out) == COCO_NAMES
    c = check_model(out, threads=1, runs=1)
    assert c.input_shape == (320, 320)


def test_export_from_the_architecture_name(tmp_path):
    res = export_model("yolov8n.yaml", imgsz=160, out=tmp_path / "arch.onnx")
    assert res.imgsz == (160, 160) and len(res.names) == 80 and res.names_from_metadata


def test_export_refuses_a_bad_imgsz(offline_weights):
    from fetchd.perception.errors import ModelError
    with pytest.raises(ModelError, match="multiple of 32"):
        export_model(offline_weights, imgsz=100)
