"""Detector choice from config, the simulator's ground-truth backend (and its boxes from a
segmentation image), and target confirmation."""

from __future__ import annotations

import numpy as np
import pytest

from fetchd import config
from fetchd.errors import ConfigError
from fetchd.perception.backends import GroundTruthDetector, make_detector
from fetchd.perception.confirmation import TargetConfirmer
from fetchd.perception.errors import ModelError
from fetchd.perception.results import Detection
from fetchd.perception.sim_truth import PYBULLET_OBJECT_MASK, boxes_from_segmentation


def det(name, conf=1.0, cid=0):
    return Detection(name, cid, conf, 10, 10, 50, 50)


def test_yolo_backend_from_config(model_path):
    cfg = config.merge(config.defaults(), {"perception": {"model": str(model_path), "threads": 1}})
    d = make_detector(cfg)
    assert d.backend == "yolo" and d.settings.threads == 1 and d.describe()["model"] == str(model_path)


def test_yolo_backend_without_a_model_is_a_model_error():
    with pytest.raises(ModelError, match="perception.model is empty"):
        make_detector(config.defaults())


def test_ground_truth_needs_the_simulator():
    cfg = config.merge(config.defaults(), {"perception": {"detector": "sim_groundtruth"}})
    with pytest.raises(ConfigError, match="only with the simulator"):
        make_detector(cfg)


def test_ground_truth_backend_filters_sorts_and_says_what_it_is():
    frame = np.zeros((480, 640, 3), np.uint8)
    source = lambda f: [det("cup", 0.5, 41), det("banana", 0.9, 46), det("bowl", 0.1, 45)]  # noqa: E731
    cfg = config.merge(config.defaults(), {"perception": {"detector": "sim_groundtruth"}})
    d = make_detector(cfg, groundtruth=source)
    assert isinstance(d, GroundTruthDetector)
    r = d.detect(frame)
    assert [x.class_name for x in r] == ["banana", "cup"] and r.image_shape == (480, 640)
    assert d.describe()["backend"] == "sim_groundtruth" and "ground truth" in d.describe()["note"]
    assert len(d.detect(frame, conf_threshold=0.6)) == 1


def test_ground_truth_refuses_unknown_classes():
    d = GroundTruthDetector(lambda f: [det("unicorn")])
    with pytest.raises(ValueError, match="unicorn"):
        d.detect(None)


def test_confirmed_after_two_frames_within_the_window():
    c = TargetConfirmer.from_config(config.defaults())
    assert (c.frames, c.window) == (2, 2.0)
    assert c.update(10.0, [det("banana"), det("banana")]) == set()      # two boxes, one frame
    assert c.update(11.5, [det("banana")]) == {"banana"}
    assert c.is_confirmed("banana", 11.5)
    assert not c.is_confirmed("banana", 13.6)                          # first sighting left the window


def test_not_confirmed_when_the_frames_are_too_far_apart():
    c = TargetConfirmer(frames=2, window=2.0)
    c.update(0.0, [det("cup")])
    assert c.update(2.5, [det("cup")]) == set()
    assert c.update(3.0, [det("cup")]) == {"cup"}


def test_late_frames_do_not_count_twice():
    c = TargetConfirmer(frames=3, window=5.0)
    c.update(1.0, [det("cup")])
    c.update(2.0, [det("cup")])
    assert c.update(1.5, [det("cup")]) == set()                         # older than the last: ignored
    assert c.update(2.0, [det("cup")]) == set()                         # same frame again: ignored
    assert c.update(3.0, [det("cup")]) == {"cup"}


def test_reset_and_min_confidence():
    c = TargetConfirmer(frames=1, window=1.0, min_confidence=0.5)
    assert c.update(0.0, [det("cup", 0.4)]) == set()
    assert c.update(0.1, [det("cup", 0.6)]) == {"cup"}
    c.reset("cup")
    assert not c.is_confirmed("cup", 0.1)
    with pytest.raises(ValueError):
        TargetConfirmer(frames=0)


# -- ground truth from a segmentation image ----------------------------------------------------

def test_boxes_from_segmentation_visible_parts_only():
    seg = np.full((100, 200), -1, np.int32)
    seg[10:30, 20:60] = 5            # a banana, fully visible
    seg[50:90, 100:150] = 7          # a cup ...
    seg[50:90, 130:150] = 2          # ... whose right part a wall (body 2, not listed) hides
    seg[0:2, 0:2] = 9                # a bowl showing 4 pixels: too few
    dets = boxes_from_segmentation(seg, {5: "banana", 7: "cup", 9: "bowl", 11: "apple"})
    by = {d.class_name: d for d in dets}
    assert set(by) == {"banana", "cup"}
    assert by["banana"].box == (20.0, 10.0, 60.0, 30.0) and by["banana"].class_id == 46
    assert by["cup"].box == (100.0, 50.0, 130.0, 90.0) and by["cup"].confidence == 1.0


def test_boxes_from_pybullet_object_and_link_ids():
    seg = np.full((10, 10), -1, np.int64)
    seg[2:4, 2:4] = 5 + ((3 + 1) << 24)          # body 5, link 3
    dets = boxes_from_segmentation(seg, {5: "cup"}, min_pixels=1, body_id_mask=PYBULLET_OBJECT_MASK)
    assert [d.box for d in dets] == [(2.0, 2.0, 4.0, 4.0)]


def test_segmentation_feeds_the_ground_truth_backend():
    seg = np.full((48, 64), -1, np.int32)
    seg[5:25, 5:25] = 3
    d = GroundTruthDetector(lambda frame: boxes_from_segmentation(seg, {3: "sports ball"}))
    assert [x.class_name for x in d.detect(np.zeros((48, 64, 3), np.uint8))] == ["sports ball"]


def test_segmentation_errors():
    with pytest.raises(ValueError, match="not a detector class"):
        boxes_from_segmentation(np.zeros((4, 4), int), {0: "unicorn"})
    with pytest.raises(ValueError, match="H×W"):
        boxes_from_segmentation(np.zeros((4, 4, 3), int), {})
