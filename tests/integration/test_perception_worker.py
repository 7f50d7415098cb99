"""The perception worker on the fake camera: events carry world positions, confirmation after 2 frames."""

import math

import pytest

from fetchd import config as config_mod
from fetchd.clock import ManualClock
from fetchd.drivers.registry import DriverSet
from fetchd.drivers.types import Odometry, Pose2D
from fetchd.events import EventBus
from fetchd.perception.pose_buffer import PoseBuffer
from fetchd.perception.results import Detection, DetectionResult, Timing
from fetchd.perception.worker import PerceptionWorker


class OneBoxDetector:
    """A detector that sees the same box in every image: the worker's placing and confirming alone."""

    backend = "one_box"

    def __init__(self, box: Detection) -> None:
        self.box = box

    def detect(self, image, **_ignored) -> DetectionResult:
        return DetectionResult((self.box,), Timing(), image.shape[:2])

    def describe(self) -> dict:
        return {"backend": self.backend, "model": None}


def test_worker_places_detections_in_the_world_and_confirms():
    cfg = config_mod.load(overrides={"fake": {"camera_width": 160, "camera_height": 120,
                                              "camera_rate_hz": 10.0}})
    clock = ManualClock()
    drivers = DriverSet(cfg, clock)
    drivers.open()
    poses = PoseBuffer()
    # the robot stands at (1, 2) facing +y; the camera looks 30 degrees down at the floor
    pose = Pose2D(1.0, 2.0, 1.5707963)
    for k in range(60):
        poses.add(Odometry(pose, 0.0, 0.0, k * 0.05))
    cam = drivers["camera"]
    w, h = cam.intrinsics.width, cam.intrinsics.height
    box = Detection("sports ball", 32, 0.9, w / 2 - 5, h / 2 - 5, w / 2 + 5, h / 2 + 5)
    detector = OneBoxDetector(box)
    events = EventBus()
    got = []
    events.subscribe(got.append)
    worker = PerceptionWorker(cfg, cam, detector, poses, events, clock)
    frames = [worker.step() for _ in range(6)]
    assert all(f is not None for f in frames)
    dets = [e for e in got if e["kind"] == "detection"]
    assert len(dets) >= 2
    assert dets[0]["confirmed"] is False and dets[-1]["confirmed"] is True
    x, y, z = dets[-1]["world"]
    # the image centre ray of a camera 0.55 m up, pitched 30 degrees down, meets the floor
    # 0.55 / tan(30 deg) = 0.95 m ahead (+y here); small offsets come from the camera mount
    assert x == pytest.approx(1.0, abs=0.05)
    assert y - 2.0 == pytest.approx(0.95, abs=0.1)
    assert z == pytest.approx(0.0, abs=0.03)
    status = worker.status()
    assert status["detector"]["backend"] == "one_box"
    assert status["targets"] and status["targets"][0]["class"] == "sports ball"
    drivers.close()


class _StubTag:
    tag_id = 2
    corners = [(20.0, 10.0), (40.0, 10.0), (40.0, 30.0), (20.0, 30.0)]
    world_normal = (0.0, -1.0, 0.02)          # facing -y, back at the robot

    def to_dict(self):
        return {"tag": 2, "destination": "banana bin", "confidence": 0.9, "world": [1.0, 2.0, 0.3]}


class _StubTags:
    def detect_frame(self, frame, poses):
        return [_StubTag()]


class _StubFace:
    name = "grace_hopper"
    confidence = 0.7
    box = (10, 12, 30, 36)

    def to_dict(self):
        return {"name": "grace_hopper", "confidence": 0.7, "box": [1, 2, 3, 4], "stamp": 0.0}


class _StubFaces:
    class known:
        names = ["grace_hopper", "astronaut"]

    def __init__(self):
        self.calls = 0

    def process(self, frame, people=()):
        self.calls += 1
        return [_StubFace()] if self.calls % 2 else None  # its own rate limit skips every other


def _tags_worker(**kw):
    """A worker with no object detector on a small fake camera, the robot standing at (1, 0):
    (worker, clock, drivers, the events it published)."""
    cfg = config_mod.load(overrides={"fake": {"camera_width": 64, "camera_height": 48}})
    clock = ManualClock()
    drivers = DriverSet(cfg, clock)
    drivers.open()
    events = EventBus()
    got = []
    events.subscribe(got.append)
    worker = PerceptionWorker(cfg, drivers["camera"], None, Pose2D(1.0, 0.0, 0.0), events, clock, **kw)
    return worker, clock, drivers, got


def test_worker_publishes_tag_and_face_detections():
    faces = _StubFaces()
    worker, clock, drivers, got = _tags_worker(tags=_StubTags(), faces=faces)
    seen = []
    worker.add_listener(lambda frame, dets: seen.append(None if dets is None else [d.class_name for d in dets]))
    for _ in range(4):
        worker.step()
        clock.advance(0.2)
    classes = [e["class"] for e in got if e["kind"] == "detection"]
    assert "tag:2" in classes and "person:grace_hopper" in classes
    tag = next(e for e in got if e.get("class") == "tag:2")
    assert tag["destination"] == "banana bin" and tag["world"] == [1.0, 2.0, 0.3]
    assert ["tag:2", "person:grace_hopper"] in seen, "listeners get tags and people with the objects"
    for name in ("tag:2", "person:grace_hopper"):   # tracked like objects, from the boxes' depth
        best = worker.best(name)
        assert best is not None and best.confirmed and best.position[0] > 1.0, name
    assert worker.facing("tag:2") == pytest.approx(-math.pi / 2, abs=1e-6)
    assert worker.facing("sports ball") is None
    status = worker.status()
    assert status["tags"]["detections"] >= 1
    assert status["faces"]["known"] == ["astronaut", "grace_hopper"]
    drivers.close()


def test_a_withdrawn_estimate_is_gone_at_once_and_comes_back_only_from_new_sightings():
    """The mission stood where a bin's estimate is and saw no tag: it withdraws the estimate.
    ``best`` and ``facing`` stop answering at once; the old sightings are forgotten, so the
    estimate returns only when the tag is confirmed again from new frames."""
    worker, clock, drivers, got = _tags_worker(tags=_StubTags())
    for _ in range(3):
        worker.step()
        clock.advance(0.2)
    assert worker.best("tag:2") is not None and worker.facing("tag:2") is not None
    assert worker.withdraw("tag:2", "not in view where it was placed") is True
    assert worker.best("tag:2") is None and worker.facing("tag:2") is None
    assert not [t for t in worker.status()["targets"] if t["class"] == "tag:2"]
    gone = [e for e in got if e.get("withdrawn")]
    assert gone and gone[-1]["class"] == "tag:2" and gone[-1]["refuted"] is True
    worker.step()                           # one new sighting: not confirmed on its own
    clock.advance(0.2)
    assert worker.best("tag:2") is None
    worker.step()                           # a second within the window confirms it again
    best = worker.best("tag:2")
    assert best is not None and best.n_observations == 2
    assert worker.withdraw("tag:9", "never seen") is False
    drivers.close()
