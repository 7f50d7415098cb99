"""The camera's geometry: intrinsics, registration and pose make depth back-project to the truth.

A pixel on a known object, back-projected through its depth, the intrinsics,
the frame's camera pose (from the head's measured joints) and the robot's true
pose, must land within 2 cm of where pybullet's ray test says that pixel's
surface point is, and within 2 cm of the object's true surface.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from fetchd.sim_driver.camera import SimCamera
from fetchd.sim_driver.head import SimHead
from fetchd.sim_driver.truth import GroundTruth
from fetchd.sim_driver.world_spec import ObjectSpec

from .helpers import lab, make_sim


def back_project(frame, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Pixels → points in the base frame (3×N)."""
    intr = frame.intrinsics
    z = frame.depth[v, u].astype(np.float64)
    pts = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z, np.ones_like(z)])
    return (frame.camera_pose @ pts)[:3]


@pytest.fixture(scope="module")
def scene():
    objects = (ObjectSpec("cup_1", "cup", 4.0, 3.1, 0.0, 0.0), ObjectSpec("bottle_1", "bottle", 4.4, 2.7, 0.0, 0.0))
    sim = make_sim(lab(objects), camera_width=320, camera_height=240)
    head = SimHead(sim, sim.clock)
    camera = SimCamera(sim, sim.clock)
    camera.keep_segmentation = True
    head.open()
    camera.open()
    head.set_target(0.1, -0.35, sim.clock.now() + 2.0)
    sim.clock.sleep_until(sim.clock.now() + 1.5)
    frame = camera.read(1.0)
    yield sim, frame, camera.segmentation(frame.seq), GroundTruth(sim)
    sim.close()


def test_intrinsics_are_d435_like():
    sim = make_sim(lab())
    try:
        camera = SimCamera(sim, sim.clock)
        assert camera.intrinsics.fx == pytest.approx(614.0 * 160 / 640)
    finally:
        sim.close()
    from fetchd.sim_driver.robot_model import camera_intrinsics
    intr = camera_intrinsics(640, 480)
    assert (intr.fx, intr.fy, intr.cx, intr.cy) == (614.0, 614.0, 319.5, 239.5)


def test_camera_pose_from_measured_joints_matches_the_true_camera(scene):
    sim, frame, _, truth = scene
    from_joints = truth.robot_world() @ frame.camera_pose
    true_cam = truth.camera_world()
    assert np.linalg.norm(from_joints[:3, 3] - true_cam[:3, 3]) < 0.005
    assert np.allclose(from_joints[:3, :3], true_cam[:3, :3], atol=0.01)
    assert frame.camera_pose[2, 3] == pytest.approx(0.55, abs=0.02)


def _object_points(scene, name):
    sim, frame, seg, truth = scene
    uid = sim.world.objects[name][0]
    v, u = np.nonzero((seg == uid) & np.isfinite(frame.depth))
    assert u.size > 50, f"{name} barely visible ({u.size} px)"
    pts_base = back_project(frame, u, v)
    return uid, u, v, (truth.robot_world() @ np.vstack([pts_base, np.ones(u.size)]))[:3]


def test_pixels_back_project_within_2cm_of_the_ray_traced_surface(scene):
    """The bottle is convex, so its collision hull (what rays hit) is the surface drawn."""
    sim, frame, _, truth = scene
    uid, u, v, pts = _object_points(scene, "bottle_1")
    cam = truth.camera_world()
    intr = frame.intrinsics
    dirs = cam[:3, :3] @ np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(u.size)])
    starts = np.repeat(cam[:3, 3:4], u.size, axis=1) + dirs * 0.1   # start clear of the camera body
    ends = starts + dirs * 5.0
    with sim.lock:
        hits = p.rayTestBatch(starts.T.tolist(), ends.T.tolist(), physicsClientId=sim.cid)
    hit_pts = np.array([h[3] for h in hits]).T
    on_object = np.array([h[0] == uid for h in hits])
    assert on_object.mean() > 0.97, "pixels the renderer drew as the bottle must be the bottle's rays"
    err = np.linalg.norm(pts[:, on_object] - hit_pts[:, on_object], axis=0)
    assert np.median(err) < 0.005
    assert err.max() < 0.02


@pytest.mark.parametrize("name", ["cup_1", "bottle_1"])
def test_object_pixels_land_on_the_true_object(scene, name):
    sim, _, _, _ = scene
    uid, _, _, pts = _object_points(scene, name)
    with sim.lock:
        lo, hi = p.getAABB(uid, physicsClientId=sim.cid)
    margin = 0.02
    inside = np.all((pts.T > np.array(lo) - margin) & (pts.T < np.array(hi) + margin), axis=1)
    assert inside.all(), f"{(~inside).sum()} of {inside.size} points more than 2 cm off the {name}"
    centre = pts.mean(axis=1)
    truth_xy = np.array(sim.body_pose(uid)[0][:2])
    assert np.linalg.norm(centre[:2] - truth_xy) < 0.045   # visible surface is the near half


def test_depth_is_nan_outside_the_valid_range(scene):
    _, frame, _, _ = scene
    finite = frame.depth[np.isfinite(frame.depth)]
    assert finite.min() >= 0.2 and finite.max() <= 10.0


def test_depth_is_nan_where_nothing_is_in_range():
    """Looking up over the 2 m walls: the sky has no depth (NaN), never a made-up far value."""
    sim = make_sim(lab())
    try:
        head, camera = SimHead(sim, sim.clock), SimCamera(sim, sim.clock)
        head.open()
        camera.open()
        head.set_target(0.0, head.limits["tilt"].upper, sim.clock.now() + 2.0)
        sim.clock.sleep_until(sim.clock.now() + 1.5)
        frame = camera.read(1.0)
        assert np.isnan(frame.depth).mean() > 0.9
    finally:
        sim.close()


def test_frame_stamp_is_the_capture_time(scene):
    sim, frame, _, _ = scene
    assert frame.stamp == pytest.approx(sim.clock.now(), abs=1e-9)
    assert frame.stamp == pytest.approx(round(frame.stamp / 0.2) * 0.2, abs=sim.clock.dt + 1e-9)
