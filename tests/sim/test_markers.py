"""Bin tags and faces render the right way round: a real tag36h11 detector reads the bin's id,
and each person's face plate shows the photo, not its mirror image."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from fetchd.sim_driver.camera import SimCamera
from fetchd.sim_driver.head import SimHead
from fetchd.sim_driver.textures import face_photo
from fetchd.sim_driver.world_spec import BinSpec, PersonSpec, WorldSpec

from .helpers import lab, make_sim


def _scene(bins=(), people=()):
    base = lab()
    return WorldSpec("lab", 0, base.size, base.rooms, base.doors, base.furniture, (), tuple(bins),
                     tuple(people), base.robot_start)


def _look(spec, pan: float, tilt: float, width=640, height=480, keep_segmentation=False):
    sim = make_sim(spec, camera_width=width, camera_height=height)
    try:
        head, camera = SimHead(sim, sim.clock), SimCamera(sim, sim.clock)
        camera.keep_segmentation = keep_segmentation
        head.open()
        camera.open()
        head.set_target(pan, tilt, sim.clock.now() + 3.0)
        sim.clock.sleep_until(sim.clock.now() + 1.5)
        frame = camera.read(1.0)
        return sim, frame, camera.segmentation(frame.seq)
    finally:
        sim.close()


@pytest.mark.parametrize("tag_id,yaw_off", [(5, 0.0), (0, math.radians(30))])
def test_opencv_reads_the_bin_tag(tag_id, yaw_off):
    spec = _scene(bins=[BinSpec(f"bin_tag{tag_id}", tag_id, 4.5, 3.0, math.pi + yaw_off)])
    _, frame, _ = _look(spec, 0.0, -0.2)
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11),
                                       cv2.aruco.DetectorParameters())
    _, ids, _ = detector.detectMarkers(cv2.cvtColor(frame.color, cv2.COLOR_RGB2GRAY))
    assert ids is not None and ids.ravel().tolist() == [tag_id]


@pytest.mark.parametrize("face", ["astronaut", "grace_hopper"])
def test_face_plates_show_the_photo_not_its_mirror(face):
    person = PersonSpec(f"person_{face}", face, 4.5, 3.0, math.pi, (0.2, 0.3, 0.6, 1.0))
    sim, frame, seg = _look(_scene(people=[person]), 0.0, 0.6, keep_segmentation=True)
    bodies = [uid for uid, (name, _cls) in sim.world.labels.items() if name == person.name]
    face_plate = max(bodies)                          # created right after the person's body
    ys, xs = np.nonzero(seg == face_plate)
    assert ys.size > 400, "the face should be well in view"
    crop = frame.color[ys.min():ys.max() + 1, xs.min():xs.max() + 1].astype(np.float32)
    photo = cv2.resize(face_photo(face), (crop.shape[1], crop.shape[0])).astype(np.float32)

    def corr(a, b):
        a, b = a - a.mean(), b - b.mean()
        return float((a * b).sum() / math.sqrt((a * a).sum() * (b * b).sum()))
    assert corr(crop, photo) > corr(crop, photo[:, ::-1]) + 0.05
