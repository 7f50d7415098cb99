"""`fetchd detect`, `fetchd model check` and `fetchd sim snapshot` from the command line."""

import json
from pathlib import Path

import pytest

from fetchd.cli.fetchd_main import main

SHARED = Path(__file__).resolve().parents[2] / "shared"
MODEL = SHARED / "models" / "yolov8n_coco_int8.onnx"
BUS = SHARED / "images" / "bus.jpg"
needs_model = pytest.mark.skipif(not (MODEL.exists() and BUS.exists()),
                                 reason=f"{MODEL} or {BUS} is absent")


@needs_model
def test_detect_json_lists_bus_and_people(capsys, tmp_path):
    out = tmp_path / "annotated.jpg"
    assert main(["detect", str(BUS), "--model", str(MODEL), "--json", "--save", str(out)]) == 0
    dets = json.loads(capsys.readouterr().out)
    classes = sorted(d["class"] for d in dets)
    assert classes == ["bus", "person", "person", "person", "person"]
    assert all(len(d["box"]) == 4 for d in dets)
    assert out.stat().st_size > 10_000


@needs_model
def test_model_check_prints_input_and_classes(capsys):
    assert main(["model", "check", str(MODEL), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["input"] == [640, 640] and info["classes"] == 80


def test_detect_errors_are_clear(capsys, tmp_path):
    assert main(["detect", str(tmp_path / "none.jpg"), "--model", "x.onnx"]) == 1
    assert "does not exist" in capsys.readouterr().err
    assert main(["detect", str(tmp_path / "none.jpg")]) == 1
    assert "no model: pass --model PATH" in capsys.readouterr().err


def test_sim_snapshot_writes_images(tmp_path, capsys):
    pytest.importorskip("pybullet")
    assert main(["sim", "snapshot", "--world", "home-1", "--out", str(tmp_path)]) == 0
    for name in ("color.png", "depth.png", "topdown.png", "depth.npy"):
        assert (tmp_path / name).stat().st_size > 0
