"""AprilTags: markers drawn by cv2.aruco, warped into a synthetic scene with an exact pose.

Each tag is rendered as a plane at a known pose in front of a pinhole camera
(the marker image mapped by the homography the pose implies), onto a textured
background, so the detected id, distance and world position can be compared
with the truth. Destinations come from a validated config.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

pytest.importorskip("pupil_apriltags", reason="pupil-apriltags not installed (pip install 'fetchd[tags]')")

from fetchd import config as config_mod                      # noqa: E402
from fetchd.drivers.types import Intrinsics, Odometry, Pose2D, RGBDFrame   # noqa: E402
from fetchd.errors import ConfigError                         # noqa: E402
from fetchd.perception import geometry as g                   # noqa: E402
from fetchd.perception.localise import LocalisationError      # noqa: E402
from fetchd.perception.pose_buffer import PoseBuffer          # noqa: E402
from fetchd.perception.tags import (Destinations, TagDetector, UnknownDestinationError,  # noqa: E402
                                    resolve_destination)

INTR = Intrinsics(640, 480, 614.0, 614.0, 319.5, 239.5)
SIZE = 0.173
CELL = 12                      # source pixels per tag cell: 8 cells black square, 2 cells white margin
CAMERA_POSE = np.eye(4)
CAMERA_POSE[:3, :3] = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
CAMERA_POSE[:3, 3] = (0.1, 0.0, 0.55)


def _marker(tag_id: int) -> np.ndarray:
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    black = cv2.aruco.generateImageMarker(dictionary, tag_id, 8 * CELL)
    return cv2.copyMakeBorder(black, 2 * CELL, 2 * CELL, 2 * CELL, 2 * CELL,
                              cv2.BORDER_CONSTANT, value=255)


def _yaw_pitch(yaw: float, pitch: float) -> np.ndarray:
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    return ry @ rx


def _background(seed: int = 3, intr: Intrinsics = INTR) -> np.ndarray:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:intr.height, 0:intr.width]
    base = 90 + 60 * np.sin(xx / 37.0) * np.cos(yy / 53.0)
    img = np.clip(base + rng.normal(0, 6, base.shape), 0, 255).astype(np.uint8)
    return np.dstack([img, (img * 0.9).astype(np.uint8), (img * 0.8).astype(np.uint8)])


def _paste(scene: np.ndarray, tag_id: int, cam_from_tag: np.ndarray, intr: Intrinsics = INTR) -> None:
    """Draw the tag (tag frame: x right, y down, z into the tag) at ``cam_from_tag``."""
    marker = _marker(tag_id)
    side_px = marker.shape[0]
    half_plate = SIZE * 12 / 8 / 2             # the white plate is 12 cells, the black square 8
    # source pixel centres are at integers, so the plate's outer edge is at -0.5 and side-0.5
    src = np.float32([[-0.5, -0.5], [side_px - 0.5, -0.5], [side_px - 0.5, side_px - 0.5],
                      [-0.5, side_px - 0.5]])
    plate = np.array([[-half_plate, -half_plate, 0], [half_plate, -half_plate, 0],
                      [half_plate, half_plate, 0], [-half_plate, half_plate, 0]])
    u, v, _ = g.project(g.transform_points(cam_from_tag, plate), intr)
    h = cv2.getPerspectiveTransform(src, np.float32(np.stack([u, v], 1)))
    warped = cv2.warpPerspective(marker, h, (intr.width, intr.height), flags=cv2.INTER_AREA,
                                 borderValue=0)
    mask = cv2.warpPerspective(np.full_like(marker, 255), h, (intr.width, intr.height),
                               flags=cv2.INTER_NEAREST, borderValue=0) > 0
    scene[mask] = warped[mask][:, None]


def _tf(r: np.ndarray, t) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m


TAGS = {2: _tf(_yaw_pitch(math.radians(25), math.radians(-10)), (-0.35, 0.05, 1.6)),
        5: _tf(_yaw_pitch(math.radians(-15), 0.0), (0.45, -0.1, 2.3))}


def _scene() -> np.ndarray:
    scene = _background()
    for tag_id, pose in TAGS.items():
        _paste(scene, tag_id, pose)
    return scene


@pytest.fixture(scope="module")
def detector() -> TagDetector:
    cfg = config_mod.load(overrides={"tags": {"size_m": SIZE, "destinations": [
        {"id": 2, "name": "banana bin"}, {"id": 5, "name": "Toy Box"}]}})
    return TagDetector.from_config(cfg)


def test_ids_and_pose_in_the_camera_frame(detector):
    found = detector.detect(_scene(), INTR)
    assert [t.tag_id for t in found] == [2, 5]
    for t in found:
        truth = TAGS[t.tag_id]
        dist = np.linalg.norm(truth[:3, 3])
        assert abs(t.distance - dist) / dist < 0.02, (t.tag_id, t.distance, dist)
        assert np.linalg.norm(t.camera_from_tag[:3, 3] - truth[:3, 3]) < 0.03 * dist
        # the tag's outward normal (−z) agrees with the truth within a few degrees
        cos = float(-t.camera_from_tag[:3, 2] @ -truth[:3, 2])
        assert math.degrees(math.acos(min(1.0, cos))) < 5.0
        assert t.corners.shape == (4, 2)
    assert [t.destination for t in found] == ["banana bin", "Toy Box"]


def test_world_pose_through_camera_pose_and_pose_buffer(detector):
    stamp = 4.0
    buf = PoseBuffer()
    for i in range(0, 301):                      # turning while the frame waits in a queue
        t = i / 50
        buf.add(Odometry(Pose2D(2.0, -1.0, 0.3 + 0.5 * t), 0.0, 0.5, t))
    scene = _scene()
    frame = RGBDFrame(scene, np.full((480, 640), np.nan, np.float32), INTR, CAMERA_POSE, stamp)
    found = detector.detect_frame(frame, buf)
    world_from_cam = g.camera_to_world(CAMERA_POSE, Pose2D(2.0, -1.0, 0.3 + 0.5 * stamp))
    for t in found:
        truth = g.transform_points(world_from_cam, TAGS[t.tag_id][:3, 3])
        assert np.linalg.norm(np.array(t.world_position) - truth) < 0.03 * t.distance
        assert t.stamp == stamp
        # the normal of an upright tag is near-horizontal in the world
        assert abs(t.world_normal[2]) < math.sin(math.radians(15))
    d = found[0].to_dict()
    assert d["tag"] == 2 and d["destination"] == "banana bin" and len(d["world"]) == 3
    late = RGBDFrame(scene, frame.depth, INTR, CAMERA_POSE, 9.0)
    with pytest.raises(LocalisationError, match="after the newest odometry"):
        detector.detect_frame(late, buf)


def test_no_tags_in_an_empty_scene(detector):
    assert detector.detect(_background(), INTR) == []
    assert detector.detect(cv2.cvtColor(_background(), cv2.COLOR_RGB2GRAY), INTR) == []


def test_auto_decimation_keeps_a_low_resolution_camera_s_range():
    """'auto' decimates each image to about 320 px wide: a 320x240 camera is searched at full
    resolution, so a tag 4.5 m away, 30° off its normal (a 14 px black square), is still found,
    where the fixed decimation 2 that suits 640x480 loses it beyond 3 m."""
    small = Intrinsics(320, 240, 307.0, 307.0, 159.5, 119.5)
    auto, fixed = TagDetector(decimate="auto"), TagDetector(decimate=2.0)
    assert (auto.decimation_for(320), auto.decimation_for(640), auto.decimation_for(1280)) == (1.0, 2.0, 4.0)
    assert fixed.decimation_for(320) == 2.0
    for dist, fixed_finds in ((3.0, True), (4.5, False)):
        scene = _background(intr=small)
        _paste(scene, 2, _tf(_yaw_pitch(math.radians(30), 0.0), (0.2, 0.1, dist)), small)
        assert [t.tag_id for t in auto.detect(scene, small)] == [2], dist
        assert bool(fixed.detect(scene, small)) is fixed_finds, dist
    with pytest.raises(ValueError, match="'auto'"):
        TagDetector(decimate=0.5)
    with pytest.raises(ConfigError, match="tags.decimate.*'auto'"):
        config_mod.load(overrides={"tags": {"decimate": "fast"}})


def test_resolve_destination_by_name_or_tag_with_a_clear_error():
    cfg = config_mod.load(overrides={"tags": {"destinations": [
        {"id": 2, "name": "banana bin"}, {"id": 5, "name": "toy box"}]}})
    assert resolve_destination("banana bin", cfg) == 2
    assert resolve_destination("the Banana-Bin", cfg) == 2
    assert resolve_destination("tag:2", cfg) == 2
    assert resolve_destination("tag 7", cfg) == 7            # any tag the family has
    with pytest.raises(UnknownDestinationError) as exc:
        resolve_destination("sock drawer", cfg)
    msg = str(exc.value)
    assert "'sock drawer'" in msg and "'banana bin' (tag 2)" in msg and "'toy box' (tag 5)" in msg
    assert "tag:N" in msg
    with pytest.raises(UnknownDestinationError, match="no tag 600 in family tag36h11"):
        resolve_destination("tag:600", cfg)
    with pytest.raises(UnknownDestinationError, match="none configured"):
        Destinations().resolve("banana bin")


@pytest.mark.parametrize("bad, expected", [
    ([{"id": 2, "name": "a"}, {"id": 2, "name": "b"}], "tag id 2 is listed twice"),
    ([{"id": 1, "name": "Bin"}, {"id": 2, "name": "bin"}], "'bin' is listed twice"),
    ([{"id": 2}], "exactly the keys id and name"),
    ([{"id": -1, "name": "x"}], "id must be an integer >= 0"),
    ([{"id": 3, "name": "tag 4"}], "reads as a tag id"),
    ({"2": "banana bin"}, "must be a list of tables"),
])
def test_config_validates_destinations(bad, expected):
    with pytest.raises(ConfigError, match=expected):
        config_mod.load(overrides={"tags": {"destinations": bad}})


def test_a_bin_tag_in_the_simulator_lands_on_the_bin(detector):
    """The sim's own tag texture, intrinsics and camera pose: the tag on a bin's face is found
    with its destination name, within 3 cm of where the world builder put it, facing the robot."""
    pytest.importorskip("pybullet", reason="the simulator needs pybullet (pip install 'fetchd[sim]')")
    from fetchd.sim_driver.camera import SimCamera
    from fetchd.sim_driver.engine import Simulation
    from fetchd.sim_driver.head import SimHead
    from fetchd.sim_driver.params import SimParams
    from fetchd.sim_driver.truth import GroundTruth
    from fetchd.sim_driver.world_spec import BinSpec, WorldSpec, walls

    size = 6.0
    bin_spec = BinSpec("bin_tag2", 2, 4.5, 3.3, math.pi)       # its tagged +x face looks back at -x
    spec = WorldSpec("lab", 0, (size, size), ((0.0, 0.0, size, size),), (), (walls((size, size), []),),
                     (), (bin_spec,), (), (3.0, 3.0, 0.0))
    sim = Simulation(SimParams.with_overrides(camera_width=640, camera_height=480, tag_ids=[2]), spec)
    try:
        cam, head = SimCamera(sim, sim.clock), SimHead(sim, sim.clock)
        cam.open()
        head.open()
        head.set_target(0.0, -0.3, sim.clock.now() + 2.0)
        sim.clock.sleep_until(sim.clock.now() + 1.0)
        frame = cam.read(1.0)
        x, y, th = GroundTruth(sim).robot_pose()
    finally:
        sim.close()
    [tag] = detector.detect_frame(frame, Pose2D(x, y, th))
    sx, _, sz = bin_spec.size
    truth = np.array([bin_spec.x - (sx / 2 + 0.002), bin_spec.y, sz / 2])   # the world builder's plate
    assert tag.tag_id == 2 and tag.destination == "banana bin"
    assert np.linalg.norm(np.array(tag.world_position) - truth) < 0.03
    assert tag.world_normal[0] < -0.99                                  # facing the robot (−x)


def test_the_shared_detectors_are_disarmed_at_exit():
    """pupil-apriltags' Detector.__del__ frees its families before the detector that uses them; run
    by the final collection it corrupted the heap and the process aborted (status 134) after a
    clean run. At exit our handler clears the pointer, so __del__ does nothing."""
    import subprocess
    import sys
    code = ("import atexit; import numpy as np; from fetchd.drivers.types import Intrinsics; "
            "from fetchd.perception.tags import TagDetector, _DETECTORS; "
            "TagDetector().detect(np.zeros((48, 64), np.uint8), Intrinsics(64, 48, 60.0, 60.0, 31.5, 23.5)); "
            "atexit._run_exitfuncs(); "
            "print(all(d.tag_detector_ptr is None for d, _ in _DETECTORS.values()) and len(_DETECTORS) > 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"
