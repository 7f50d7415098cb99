"""Negative evidence: a confirmed estimate whose spot is seen empty is withdrawn, and only then.

Synthetic frames from a camera on a mast at a fixed pose: a flat depth image (a wall
at WALL m, or nearer where an occluder is painted in) and a detector result chosen
per frame. The tracker is first given a confirmed banana by two placed detections,
then frames in which the detector finds nothing (or finds it, or the spot is hidden,
out of view, too far).
"""

from __future__ import annotations

import numpy as np
import pytest

from fetchd.drivers.types import Intrinsics, Pose2D, RGBDFrame
from fetchd.perception import geometry as g
from fetchd.perception.localise import Localisation, TargetTracker
from fetchd.perception.refutation import MAX_RANGE, Refuter, in_plain_view, view_of
from fetchd.perception.results import Detection

INTR = Intrinsics(320, 240, 277.0, 277.0, 159.5, 119.5)
OPTICAL_IN_BASE = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
CAMERA_POSE = np.eye(4)
CAMERA_POSE[:3, :3] = OPTICAL_IN_BASE
CAMERA_POSE[:3, 3] = (-0.07, 0.0, 0.55)
POSE = Pose2D(1.0, 2.0, 0.3)
MISSES = 5


def _ahead(distance: float, lateral: float = 0.0, height: float = 0.55) -> np.ndarray:
    """A world point ``distance`` m ahead of the camera (``lateral`` to its left), at ``height``."""
    c, s = np.cos(POSE.theta), np.sin(POSE.theta)
    cam = np.array([POSE.x + c * -0.07, POSE.y + s * -0.07])
    return np.array([cam[0] + c * distance - s * lateral, cam[1] + s * distance + c * lateral, height])


def _frame(stamp: float, wall: float, occluder_at: float | None = None) -> RGBDFrame:
    depth = np.full((INTR.height, INTR.width), wall, np.float32)
    if occluder_at is not None:
        depth[:, :] = occluder_at
    frame = RGBDFrame(np.zeros((INTR.height, INTR.width, 3), np.uint8), depth, INTR, CAMERA_POSE,
                      stamp, seq=int(stamp * 10))
    frame.validate()
    return frame


def _box_of(point, half: float = 10.0) -> tuple[float, float, float, float]:
    view = view_of(_frame(0.0, 5.0), POSE, point)
    return (view.u - half, view.v - half, view.u + half, view.v + half)


def _confirmed_tracker(point) -> TargetTracker:
    """A tracker holding a confirmed banana at ``point``: two frames whose wall stands at its depth."""
    tracker = TargetTracker(frames=2, window=2.0, refute_misses=MISSES)
    z = float(view_of(_frame(0.0, 5.0), POSE, point).z)
    for stamp in (0.0, 0.2):
        tracker.observe(_frame(stamp, z), [Detection("banana", 46, 0.9, *_box_of(point))], POSE,
                        looks_for={"banana"}.__contains__)
    assert tracker.best("banana") is not None and tracker.best("banana").confirmed
    return tracker


def _empty_frames(tracker, n, wall, start=1.0, occluder_at=None, detections=(), looks_for=None):
    looks_for = looks_for if looks_for is not None else {"banana"}.__contains__
    refuted = []
    for i in range(n):
        tracker.observe(_frame(start + 0.2 * i, wall, occluder_at), list(detections), POSE,
                        looks_for=looks_for)
        refuted += tracker.refuted
    return refuted


def test_a_spot_seen_empty_for_the_set_number_of_frames_is_withdrawn():
    spot = _ahead(1.5, 0.1, 0.45)
    tracker = _confirmed_tracker(spot)
    z = view_of(_frame(0, 5.0), POSE, spot).z
    assert _empty_frames(tracker, MISSES - 1, wall=z) == []
    assert tracker.best("banana") is not None          # one frame short: still believed
    gone = _empty_frames(tracker, 1, wall=z, start=5.0)
    assert [t.class_name for t in gone] == ["banana"]
    assert tracker.best("banana") is None


def test_a_detection_at_the_spot_resets_the_count():
    spot = _ahead(1.5, 0.0, 0.45)
    tracker = _confirmed_tracker(spot)
    z = view_of(_frame(0, 5.0), POSE, spot).z
    # an unplaceable detection (no depth would do, here the wall behind) that covers the spot
    covering = Detection("banana", 46, 0.9, *_box_of(spot, half=4.0))
    for round_ in range(3):
        assert _empty_frames(tracker, MISSES - 1, wall=z, start=10.0 * round_ + 1) == []
        tracker.observe(_frame(10.0 * round_ + 5, 9.0), [covering], POSE, looks_for={"banana"}.__contains__)
    assert tracker.best("banana") is not None


@pytest.mark.parametrize("case", ["hidden", "too far", "out of view", "not looked for"])
def test_a_spot_not_in_plain_view_never_counts(case):
    lateral, distance, occluder, looks_for = 0.0, 1.5, None, None
    if case == "too far":
        distance = MAX_RANGE + 0.5
    elif case == "out of view":
        lateral = 1.6                      # 47 degrees left of a 60 degree field of view
    elif case == "hidden":
        occluder = 0.8                     # something 0.7 m in front of the spot
    elif case == "not looked for":
        looks_for = {"cup"}.__contains__   # a frame from a detector that finds no bananas
    spot = _ahead(distance, lateral, 0.45)
    tracker = _confirmed_tracker(spot) if case != "out of view" else None
    if tracker is None:                    # out of view: confirm it from a turned camera's placements
        tracker = TargetTracker(frames=2, window=2.0, refute_misses=MISSES)
        for stamp in (0.0, 0.2):
            loc = Localisation(tuple(spot), (0, 0, 0), (0, 0, 0), POSE, stamp, 10, 10, 0.0, 1.0)
            tracker.update(stamp, [(Detection("banana", 46, 0.9, 0, 0, 1, 1), loc)])
    z = np.linalg.norm(spot[:2] - _ahead(0.0)[:2])
    assert _empty_frames(tracker, 3 * MISSES, wall=z + 0.05, occluder_at=occluder, looks_for=looks_for) == []
    assert tracker.best("banana") is not None


def test_no_depth_at_the_spot_is_inconclusive():
    spot = _ahead(1.5, 0.0, 0.45)
    view = view_of(_frame(0, float("nan")), POSE, spot)
    assert not in_plain_view(_frame(0, float("nan")), view)


def test_refuter_rejects_a_zero_count():
    with pytest.raises(ValueError, match="at least 1"):
        Refuter(0)


def test_the_view_projects_like_back_projection():
    """view_of is the inverse of localisation's back-projection: a pixel at a depth comes back."""
    frame = _frame(0, 3.0)
    p_cam = g.backproject(200.0, 150.0, 2.0, INTR)
    world = g.transform_points(g.camera_to_world(CAMERA_POSE, POSE), p_cam)
    view = view_of(frame, POSE, world)
    assert view.u == pytest.approx(200.0) and view.v == pytest.approx(150.0) and view.z == pytest.approx(2.0)
    assert view.depth == pytest.approx(3.0)
