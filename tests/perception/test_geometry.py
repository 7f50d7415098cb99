"""Geometry: back-projection to the millimetre, transform round trips, registration shifts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fetchd.drivers.types import Intrinsics, Pose2D
from fetchd.perception import geometry as g

INTR = Intrinsics(640, 480, 614.0, 614.0, 319.5, 239.5)


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _tf(r: np.ndarray, p) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = p
    return t


def _plane_depth(intr: Intrinsics, normal, offset: float) -> np.ndarray:
    """Depth image of the plane n·X = offset seen by a pinhole camera (NaN where behind)."""
    u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, float)], -1)
    z = offset / (rays @ np.asarray(normal, float))
    z[z <= 0] = np.nan
    return z.astype(np.float32)


def test_backproject_project_round_trip():
    u = np.array([0.0, 319.5, 600.25])
    v = np.array([5.0, 239.5, 470.0])
    z = np.array([0.4, 1.0, 7.5])
    pts = g.backproject(u, v, z, INTR)
    u2, v2, z2 = g.project(pts, INTR)
    np.testing.assert_allclose(u2, u, atol=1e-9)
    np.testing.assert_allclose(v2, v, atol=1e-9)
    np.testing.assert_allclose(z2, z, atol=1e-12)
    np.testing.assert_allclose(pts[1], [0.0, 0.0, 1.0])


def test_box_on_fronto_parallel_plane_within_a_millimetre():
    depth = np.full((480, 640), 1.5, np.float32)
    box = (300.0, 200.0, 400.0, 280.0)
    point, est = g.box_point(depth, box, INTR)
    truth = g.backproject(350.0, 240.0, 1.5, INTR)
    assert np.linalg.norm(point - truth) < 1e-3
    assert est.n_inliers == est.n_valid == est.n_core
    assert est.support == 1.0 and est.spread == 0.0


def test_box_on_slanted_plane_within_a_millimetre():
    # a plane tilted 30° about the camera's vertical axis, 2 m ahead on the axis
    n = _rot("y", math.radians(30)) @ np.array([0.0, 0.0, 1.0])
    depth = _plane_depth(INTR, n, 2.0 * n[2])
    box = (280.0, 200.0, 360.0, 280.0)
    point, est = g.box_point(depth, box, INTR)
    # the estimate lies on the plane, at the pixel it reports
    assert abs(point @ n - 2.0 * n[2]) < 1e-3
    truth = g.backproject(est.u, est.v, depth[int(est.v), int(est.u)], INTR)
    assert np.linalg.norm(point - truth) < 1e-3
    assert abs(est.u - 320.0) <= 1.0 and abs(est.v - 240.0) <= 1.0


def test_object_in_front_of_wall_rejects_background_and_noise():
    rng = np.random.default_rng(7)
    depth = np.full((480, 640), 3.0, np.float32)          # wall
    depth[210:270, 290:350] = 1.2                          # the object's front face
    depth += rng.normal(0, 0.003, depth.shape).astype(np.float32)
    depth[215:225, 300:310] = np.nan                       # a hole in the depth
    depth[240, 320] = 0.3                                  # a flying pixel
    # a loose detection box: its core is ~45 % wall (median of the core would be 1.2 or
    # 3.0 by luck of the count), the nearest sizeable cluster is the object
    box = (240.0, 160.0, 400.0, 320.0)
    point, est = g.box_point(depth, box, INTR)
    assert abs(est.z - 1.2) < 2e-3
    assert 0.4 < est.support < 0.7
    assert np.linalg.norm(point - g.backproject(319.5, 239.5, 1.2, INTR)) < 3e-3
    # a single centre pixel would have been fooled by the flying pixel
    assert abs(float(depth[240, 320]) - 1.2) > 0.5


def test_box_without_depth_is_none_and_bad_box_raises():
    depth = np.full((480, 640), np.nan, np.float32)
    assert g.box_depth(depth, (10, 10, 50, 50)) is None
    with pytest.raises(ValueError, match="x1 < x2"):
        g.box_depth(depth, (50, 10, 10, 50))


def test_transforms_round_trip():
    cam = _tf(_rot("z", 0.3) @ _rot("y", -0.4) @ _rot("x", -math.pi / 2), (0.1, -0.02, 0.55))
    pose = Pose2D(1.5, -2.0, 2.8)
    pts = np.array([[0.0, 0.0, 1.0], [0.3, -0.2, 2.5], [-1.0, 0.5, 0.7]])
    world_from_cam = g.camera_to_world(cam, pose)
    world = g.transform_points(world_from_cam, pts)
    back = g.transform_points(g.invert_transform(world_from_cam), world)
    np.testing.assert_allclose(back, pts, atol=1e-12)
    np.testing.assert_allclose(g.invert_transform(cam) @ cam, np.eye(4), atol=1e-12)
    p2 = g.matrix_pose2d(g.pose2d_matrix(pose))
    assert (p2.x, p2.y) == pytest.approx((pose.x, pose.y)) and p2.theta == pytest.approx(pose.theta)
    # a point 1 m ahead of a base at (1, 2) facing +y is at (1, 3)
    ahead = g.transform_points(g.pose2d_matrix(Pose2D(1.0, 2.0, math.pi / 2)), [1.0, 0.0, 0.0])
    np.testing.assert_allclose(ahead, [1.0, 3.0, 0.0], atol=1e-12)


def _scene_depth() -> np.ndarray:
    depth = np.full((480, 640), 2.5, np.float32)
    depth[200:280, 300:360] = 1.0
    return depth


def test_registration_undoes_the_sims_pixel_shift():
    truth = _scene_depth()
    shift = 7
    shifted = np.full_like(truth, np.nan)            # exactly what the sim's knob does
    shifted[:, shift:] = truth[:, :-shift]
    reg = g.register_depth(shifted, g.shifted_depth_intrinsics(INTR, shift), INTR)
    np.testing.assert_array_equal(reg[:, : 640 - shift], truth[:, : 640 - shift])
    assert np.isnan(reg[:, 640 - shift:]).all()


def test_registration_with_a_baseline_moves_by_disparity_and_z_buffers():
    truth = _scene_depth()
    baseline = 0.05        # depth camera 5 cm left of colour: colour_from_depth shifts x by -5 cm
    color_from_depth = _tf(np.eye(3), (-baseline, 0.0, 0.0))
    reg = g.register_depth(truth, INTR, INTR, color_from_depth)
    # the near box moves left by f·b/z = 30.7 px, the far wall by 12.3 px
    row = reg[240]
    edge_near = int(np.flatnonzero(np.isclose(row, 1.0))[0])
    assert edge_near == 300 - round(614 * baseline / 1.0)
    assert np.isclose(row[edge_near + 10], 1.0)
    # where the box and the shifted wall overlap, the box (nearer) wins
    assert (np.nan_to_num(reg) <= 2.5 + 1e-6).all()
    assert np.isclose(reg[240, 330 - 31], 1.0)
    # the disoccluded strip behind the box's right edge has no depth
    assert np.isnan(reg[240, 360 - 30:360 - 12]).all()


def test_registration_to_a_different_resolution():
    depth_intr = Intrinsics(320, 240, 307.0, 307.0, 159.5, 119.5)
    depth = np.full((240, 320), 1.25, np.float32)
    reg = g.register_depth(depth, depth_intr, INTR)
    core = reg[100:380, 100:540]
    assert np.nanmax(np.abs(core - 1.25)) < 1e-6
    assert np.isfinite(core).mean() > 0.2     # pinholes are NaN, not invented
    with pytest.raises(ValueError, match="depth intrinsics"):
        g.register_depth(depth, INTR, INTR)
