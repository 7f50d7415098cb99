"""The run-time detector on the shared model and photo, its errors and its target check."""

from __future__ import annotations

import numpy as np
import pytest

from fetchd import config
from fetchd.errors import FetchdError
from fetchd.perception.coco import COCO_NAMES
from fetchd.perception.detector import DetectorSettings, YoloDetector, names_for_model
from fetchd.perception.errors import ModelError, UnknownTargetError
from fetchd.perception.targets import validate_target


# -- the shared model on bus.jpg ---------------------------------------------------------------

def test_bus_gives_four_people_and_one_bus(detector, bus_bgr):
    result = detector.detect(bus_bgr, bgr=True)
    classes = sorted(d.class_name for d in result)
    assert classes == ["bus", "person", "person", "person", "person"], [d.to_dict() for d in result]
    bus = result.of_class("bus")[0]
    assert bus.confidence == pytest.approx(0.82, abs=0.02)
    # The bus fills most of the photo's width, in its upper-middle part.
    h, w = bus_bgr.shape[:2]
    assert bus.width > 0.8 * w and 200 < bus.y1 < 260 and 740 < bus.y2 < 800
    for d in result:
        assert 0 <= d.x1 < d.x2 <= w and 0 <= d.y1 < d.y2 <= h
        assert 0.25 < d.confidence <= 1.0
    confs = [d.confidence for d in result]
    assert confs == sorted(confs, reverse=True)
    assert result.image_shape == (h, w)
    t = result.timing
    assert t.preprocess_ms > 0 and t.inference_ms > 0 and t.postprocess_ms > 0
    assert t.total_ms == pytest.approx(t.preprocess_ms + t.inference_ms + t.postprocess_ms)


def test_rgb_input_gives_the_same_detections_as_bgr(detector, bus_bgr):
    a = detector.detect(bus_bgr, bgr=True)
    b = detector.detect(np.ascontiguousarray(bus_bgr[..., ::-1]))
    assert [d.to_dict() for d in a] == [d.to_dict() for d in b]


def test_strided_views_are_accepted(detector, bus_bgr):
    a = detector.detect(bus_bgr, bgr=True)
    b = detector.detect(bus_bgr[..., ::-1])                       # an RGB view, not a copy
    c = detector.detect(np.asfortranarray(bus_bgr), bgr=True)
    assert [d.to_dict() for d in a] == [d.to_dict() for d in b] == [d.to_dict() for d in c]


def test_thresholds_come_from_the_settings_and_per_call(detector, bus_bgr):
    assert len(detector.detect(bus_bgr, bgr=True, conf_threshold=0.5)) == 4   # the 0.31 person goes
    strict = YoloDetector(detector.path, DetectorSettings(conf_threshold=0.5, threads=1))
    assert len(strict.detect(bus_bgr, bgr=True)) == 4
    assert len(detector.detect(bus_bgr, bgr=True, conf_threshold=0.99)) == 0


def test_settings_from_config_defaults():
    s = DetectorSettings.from_config(config.defaults())
    assert (s.conf_threshold, s.iou_threshold, s.imgsz) == (0.25, 0.45, 640)
    assert s == DetectorSettings.from_config(config.defaults()["perception"])
    cfg = config.merge(config.defaults(), {"perception": {"threads": 1, "conf_threshold": 0.4}})
    s = DetectorSettings.from_config(cfg)
    assert (s.threads, s.conf_threshold) == (1, 0.4)


def test_model_facts_come_from_its_metadata(detector):
    assert detector.input_shape == (640, 640)
    assert detector.info.names_from_metadata
    assert detector.names == COCO_NAMES
    d = detector.describe()
    assert d["backend"] == "yolo" and d["classes"] == 80 and d["threads"] == 2


def test_bad_images_are_refused(detector):
    with pytest.raises(ValueError, match="H×W×3"):
        detector.detect(np.zeros((10, 10), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        detector.detect(np.zeros((10, 10, 3), np.float32))


def test_blank_image_gives_nothing(detector):
    assert len(detector.detect(np.full((480, 640, 3), 114, np.uint8))) == 0


# -- a missing or corrupt model ----------------------------------------------------------------

def _assert_helpful(exc: BaseException, path) -> None:
    msg = str(exc)
    assert isinstance(exc, FetchdError)
    assert str(path) in msg
    assert "fetchd model export --weights yolov8n.pt" in msg and "perception.model" in msg


def test_missing_model_names_the_path_and_the_remedy(tmp_path):
    p = tmp_path / "nope.onnx"
    with pytest.raises(ModelError) as ei:
        YoloDetector(p)
    _assert_helpful(ei.value, p)
    assert "does not exist" in str(ei.value)


def test_empty_model_setting_says_none_is_configured():
    with pytest.raises(ModelError, match="perception.model is empty"):
        YoloDetector("")


def test_directory_instead_of_model(tmp_path):
    with pytest.raises(ModelError, match="is a directory") as ei:
        YoloDetector(tmp_path)
    _assert_helpful(ei.value, tmp_path)


@pytest.mark.parametrize("content", [b"", b"this is not an onnx file\n" * 10, bytes(range(256)) * 64])
def test_corrupt_model_is_a_clear_error(tmp_path, content):
    p = tmp_path / "broken.onnx"
    p.write_bytes(content)
    with pytest.raises(ModelError, match="cannot be loaded") as ei:
        YoloDetector(p)
    _assert_helpful(ei.value, p)


def test_truncated_model_is_a_clear_error(tmp_path, model_path):
    p = tmp_path / "truncated.onnx"
    data = model_path.read_bytes()
    p.write_bytes(data[: len(data) // 3])
    with pytest.raises(ModelError) as ei:
        YoloDetector(p)
    _assert_helpful(ei.value, p)


def test_pytorch_weights_point_to_export(tmp_path):
    p = tmp_path / "yolov8n.pt"
    p.write_bytes(b"PK\x03\x04")
    with pytest.raises(ModelError, match="fetchd model export --weights"):
        YoloDetector(p)


# -- names and target validation ---------------------------------------------------------------

def test_names_for_model(model_path):
    names = names_for_model(model_path)
    assert names == COCO_NAMES and names[0] == "person" and names[46] == "banana"
    assert names_for_model(str(model_path)) is names           # cached per file version
    assert names_for_model("") == COCO_NAMES                   # no model: sim ground truth, COCO


def test_names_for_missing_model_is_a_model_error(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        names_for_model(tmp_path / "missing.onnx")


@pytest.mark.parametrize("spoken, expected", [
    ("banana", "banana"), ("Banana", "banana"), ("  sports   ball ", "sports ball"),
    ("sports_ball", "sports ball"), ("teddy-bear", "teddy bear"), ("bananas", "banana"),
    ("buses", "bus"), ("cups", "cup"), ("bus", "bus"), ("TV", "tv"),
])
def test_validate_target_accepts_model_names(spoken, expected):
    assert validate_target(spoken, COCO_NAMES) == expected


@pytest.mark.parametrize("spoken", ["unicorn", "", "   ", "glasses of wine"])
def test_validate_target_rejects_with_the_list(spoken):
    with pytest.raises(UnknownTargetError) as ei:
        validate_target(spoken, COCO_NAMES)
    msg = str(ei.value)
    assert isinstance(ei.value, FetchdError)
    assert repr(spoken) in msg and "it can detect:" in msg
    assert "banana" in msg and "toothbrush" in msg and "sports ball" in msg
    assert ei.value.names == COCO_NAMES


def test_validate_target_with_a_custom_model_list():
    names = ("red block", "blue block")
    assert validate_target("red blocks", names) == "red block"
    with pytest.raises(UnknownTargetError, match="red block, blue block"):
        validate_target("banana", names)
