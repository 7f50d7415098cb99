"""A round object seen from a camera barely above it is measured whole, not as its visible half.

The case that found it: in random worlds 2 and 3 a banana lay on a 0.42–0.44 m
table with the camera 0.54 m up, 10° above it. The line of sight grazed the
banana's far flank, the sweep measured 1.8–2.0 cm of its 3.7 cm girth, and the
mission ended "too narrow". The sweep now mirrors the side it sees about the
object's crest (:func:`~fetchd.manipulation.sweep._mirror_about_crest`). Here:
a lying cylinder (a banana's girth) rendered exactly, and the crest finder on
profiles with and without a peak. Also: a grasp frame saved and planned again
(``fetchd grasp``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fetchd.description import DEFAULT
from fetchd.errors import FetchdError
from fetchd.manipulation.cloud import box_cloud
from fetchd.manipulation.frame_file import load_grasp_frame, save_grasp_frame
from fetchd.manipulation.params import GraspSettings
from fetchd.manipulation.plan import GraspRejected, fit_support, plan_grasp
from fetchd.manipulation.cluster import segment_object
from fetchd.manipulation.sweep import _crest, min_width_sweep, object_shape, pad_height
from fetchd.testing.grasp_scenes import Cuboid, Log, look_at, object_box, render

GRIPPER = DEFAULT.arm.gripper
SETTINGS = GraspSettings()
GIRTH = 0.037


def log_on_table(distance: float, yaw_deg: float, table: float = 0.42, seed: int = 1):
    objects = [Log(distance, 0.0, table, GIRTH / 2, 0.16, math.radians(yaw_deg)),
               Cuboid(distance + 0.2, 0.0, 0.0, 0.7, 1.2, table)]
    frame, labels = render(objects, look_at((distance, 0.0, table + 0.03)), noise=0.002, seed=seed)
    return frame, object_box(labels, 0)


def sweep_of(frame, box, *, with_view: bool = True):
    """The planner's sweep on the frame (as :func:`~fetchd.manipulation.plan._candidates` runs it),
    before the reach check: these views are at the edge of the arm's workspace."""
    cloud = box_cloud(frame, box, margin=SETTINGS.box_margin, max_points=SETTINGS.max_points)
    plane = fit_support(cloud, SETTINGS)
    seg = segment_object(cloud, plane, threshold=SETTINGS.plane_threshold, eps=SETTINGS.cluster_eps,
                         min_points=SETTINGS.cluster_min_points)
    shape = object_shape(seg.object_points, plane)
    tip = pad_height(shape.top, shape.support_z, GRIPPER, SETTINGS) - GRIPPER.finger_length / 2
    between = seg.object_points[:, 2] >= tip
    view = np.asarray(shape.centroid[:2]) - cloud.ray_origin[:2]
    depression = math.degrees(math.atan2(cloud.ray_origin[2] - shape.top, float(np.linalg.norm(view))))
    sweep = min_width_sweep(seg.object_points[between], seg.neighbour_points, GRIPPER, SETTINGS,
                            up=seg.object_up[between], view=view if with_view else None,
                            behind=seg.object_behind[between])
    return sweep, depression


@pytest.mark.parametrize("yaw_deg", [30.0, 60.0])
def test_a_lying_cylinder_seen_from_just_above_is_not_too_narrow(yaw_deg):
    frame, box = log_on_table(0.38, yaw_deg)
    sweep, depression = sweep_of(frame, box)
    assert depression < 15.0                                # the view that hid the far flank
    assert sweep.verdict == "ok"
    best = sweep.candidates[0]
    assert best.width == pytest.approx(GIRTH, abs=0.008)
    # closing across the cylinder (within 30°: a chord 15 % longer), not along it
    across = math.radians(yaw_deg) + math.pi / 2
    assert abs(math.degrees(math.remainder(best.yaw - across, math.pi))) <= 30.0 + 1e-6


def test_without_the_view_the_visible_half_alone_is_measured():
    """The peer: the same frame swept blind (no view, so no mirroring) finds the sliver."""
    frame, box = log_on_table(0.38, 60.0)
    blind, _ = sweep_of(frame, box, with_view=False)
    assert blind.min_width < 0.026


def test_a_cylinder_seen_from_above_keeps_its_measured_width():
    """50° above the floor the far flank is seen: mirroring changes nothing that matters."""
    frame, box = log_on_table(0.38, 60.0, table=0.0)
    sweep, depression = sweep_of(frame, box)
    assert depression > 40.0
    assert sweep.verdict == "ok" and sweep.candidates[0].width == pytest.approx(GIRTH, abs=0.006)


def test_the_crest_is_the_peak_of_a_round_profile_and_the_middle_of_a_flat_one():
    s = np.linspace(-0.018, 0.004, 40)                   # the near side and a little past the top
    pa = s[:, None]
    band = np.ones((s.size, 1), dtype=bool)
    round_top = np.sqrt(np.maximum(0.0185 ** 2 - s ** 2, 0.0))
    assert _crest(pa, band, round_top)[0] == pytest.approx(0.0, abs=0.0015)
    flat = np.full(s.size, 0.05) + np.random.default_rng(3).normal(0.0, 0.001, s.size)
    assert _crest(pa, band, flat)[0] == pytest.approx(float(np.mean(s)), abs=0.004)


def test_a_saved_grasp_frame_plans_the_same(tmp_path):
    frame, box = log_on_table(0.30, 90.0, table=0.0)
    path = save_grasp_frame(tmp_path / "grasp.npz", frame, box, "banana")
    saved = load_grasp_frame(path)
    assert saved.label == "banana" and saved.box == pytest.approx(box)
    np.testing.assert_array_equal(saved.frame.depth, frame.depth)
    try:
        a = plan_grasp(frame, box)
        b = plan_grasp(saved.frame, saved.box)
        assert a == b
    except GraspRejected as exc:
        with pytest.raises(GraspRejected) as again:
            plan_grasp(saved.frame, saved.box)
        assert again.value.cause == exc.cause


def test_a_foreign_file_is_refused_with_what_it_lacks(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, color=np.zeros((2, 2, 3), np.uint8))
    with pytest.raises(FetchdError, match="not a grasp frame file: no depth"):
        load_grasp_frame(path)
    (tmp_path / "junk.npz").write_bytes(b"not numpy")
    with pytest.raises(FetchdError, match="cannot read a grasp frame"):
        load_grasp_frame(tmp_path / "junk.npz")
