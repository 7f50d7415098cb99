"""Reading class names and input size from a model's metadata, with the fallbacks."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from fetchd.perception.coco import COCO_NAMES, fallback_names
from fetchd.perception.model_info import parse_imgsz, parse_names, read_model_info


class FakeSession:
    """Just the parts of an onnxruntime.InferenceSession that read_model_info looks at."""

    def __init__(self, in_shape=(1, 3, 640, 640), out_shape=(1, 84, 8400), meta=None):
        self._in = [SimpleNamespace(name="images", shape=list(in_shape), type="tensor(float)")]
        self._out = [SimpleNamespace(name="output0", shape=list(out_shape), type="tensor(float)")]
        self._meta = SimpleNamespace(custom_metadata_map=dict(meta or {}))

    def get_inputs(self):
        return self._in

    def get_outputs(self):
        return self._out

    def get_modelmeta(self):
        return self._meta


def test_parse_names_dict_literal():
    assert parse_names("{0: 'person', 1: 'bicycle'}") == ("person", "bicycle")
    assert parse_names("{1: 'b', 0: 'a'}") == ("a", "b")
    assert parse_names("['x', 'y']") == ("x", "y")


@pytest.mark.parametrize("bad", [None, "", "{0: 'a', 2: 'c'}", "{0: 1}", "__import__('os')",
                                 "{'a': 'b'}", "not python", "42"])
def test_parse_names_rejects_garbage(bad):
    assert parse_names(bad) is None


def test_parse_imgsz():
    assert parse_imgsz("[640, 640]") == (640, 640)
    assert parse_imgsz("[480, 640]") == (480, 640)
    assert parse_imgsz("320") == (320, 320)
    assert parse_imgsz("[0, 1]") is None and parse_imgsz(None) is None


def test_names_from_metadata():
    info = read_model_info(FakeSession(out_shape=(1, 6, 8400), meta={"names": "{0: 'red', 1: 'blue'}"}),
                           "m.onnx", 640)
    assert info.names == ("red", "blue") and info.names_from_metadata and info.num_classes == 2


def test_no_metadata_falls_back_to_coco_for_80_classes():
    info = read_model_info(FakeSession(), "m.onnx", 640)
    assert info.names == COCO_NAMES and not info.names_from_metadata


def test_names_of_the_wrong_count_are_not_trusted():
    info = read_model_info(FakeSession(out_shape=(1, 7, 100), meta={"names": "{0: 'a'}"}), "m.onnx", 640)
    assert info.names == ("class_0", "class_1", "class_2") == fallback_names(3)


def test_dynamic_input_uses_metadata_then_setting():
    dyn = (1, 3, "height", "width")
    assert read_model_info(FakeSession(in_shape=dyn, meta={"imgsz": "[480, 640]"}), "m", 320).input_shape \
        == (480, 640)
    info = read_model_info(FakeSession(in_shape=dyn), "m", 320)
    assert info.input_shape == (320, 320) and info.dynamic_input


@pytest.mark.parametrize("session, match", [
    (FakeSession(meta={"end2end": "True"}), "end2end"),
    (FakeSession(meta={"task": "segment"}), "segment"),
    (FakeSession(in_shape=(1, 1, 640, 640)), "3 input channels"),
    (FakeSession(in_shape=(1, 640, 640)), "4-D"),
    (FakeSession(out_shape=(1, 4, 8400)), "at least 5"),
    (FakeSession(out_shape=(84, 8400)), "3-D output"),
])
def test_unsupported_layouts_are_refused(session, match):
    with pytest.raises(ValueError, match=match):
        read_model_info(session, "m.onnx", 640)
