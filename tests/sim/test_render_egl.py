"""The EGL renderer (``sim.renderer = "egl"``) draws the same geometry as the tiny renderer.

It is the fast path for the benches (bench/sim_speed.py), so it must keep the
frame's contract: depth registered to colour, back-projecting to the true
surfaces. The two renderers sample pixels at different points (corners vs
centres, :mod:`fetchd.sim_driver.render_backend`); with the projection taking
that into account their depth agrees to a fraction of a millimetre and their
segmentation (what the ground-truth detector reads) pixel for pixel but for
edges. Skipped where no EGL display can be made (no libEGL / Mesa).
"""

from __future__ import annotations

import numpy as np
import pytest

from fetchd.errors import ConfigError, DriverUnavailable
from fetchd.sim_driver.camera import SimCamera, projection_matrix
from fetchd.sim_driver.head import SimHead
from fetchd.sim_driver.params import SimParams
from fetchd.sim_driver.render_backend import renderer
from fetchd.sim_driver.robot_model import camera_intrinsics
from fetchd.sim_driver.truth import GroundTruth
from fetchd.sim_driver.world_spec import ObjectSpec

from .helpers import lab, make_sim

OBJECTS = (ObjectSpec("cup_1", "cup", 4.0, 3.1, 0.0, 0.0), ObjectSpec("bottle_1", "bottle", 4.4, 2.7, 0.0, 0.0))


def _view(name: str, pan: float, tilt: float):
    """One frame (and its segmentation and the true camera pose) from the middle of a lab."""
    try:
        sim = make_sim(lab(OBJECTS), renderer=name, camera_width=320, camera_height=240)
    except DriverUnavailable as exc:
        pytest.skip(f"no EGL here: {exc}")
    try:
        head, camera = SimHead(sim, sim.clock), SimCamera(sim, sim.clock)
        camera.keep_segmentation = True
        head.open()
        camera.open()
        head.set_target(pan, tilt, sim.clock.now() + 2.0)
        sim.clock.sleep_until(1.5)
        frame = camera.read(1.0)
        return frame, camera.segmentation(frame.seq), GroundTruth(sim).camera_world()
    finally:
        sim.close()


@pytest.fixture(scope="module")
def views():
    return {name: _view(name, 0.5, -0.35) for name in ("tiny", "egl")}


def test_egl_depth_matches_the_tiny_renderers(views):
    (tiny, _, _), (egl, _, _) = views["tiny"], views["egl"]
    both = np.isfinite(tiny.depth) & np.isfinite(egl.depth)
    assert both.mean() > 0.9, "the same pixels have depth"
    assert (np.isfinite(tiny.depth) != np.isfinite(egl.depth)).mean() < 0.01
    diff = np.abs(tiny.depth[both] - egl.depth[both])
    assert np.median(diff) < 0.001
    assert (diff > 0.01).mean() < 0.005, "only object edges may differ by more than 1 cm"


def test_egl_segmentation_matches_the_tiny_renderers(views):
    (_, tiny_seg, _), (_, egl_seg, _) = views["tiny"], views["egl"]
    assert (tiny_seg == egl_seg).mean() > 0.99
    assert set(np.unique(tiny_seg)) == set(np.unique(egl_seg))


def test_egl_floor_pixels_back_project_onto_the_floor():
    frame, seg, cam = _view("egl", 0.0, -0.6)
    intr = frame.intrinsics
    v, u = np.nonzero(np.isfinite(frame.depth) & (seg == 0))      # body 0: the floor
    assert u.size > 1000
    z = frame.depth[v, u].astype(np.float64)
    pts = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z, np.ones_like(z)])
    height = (cam @ pts)[2]
    assert abs(np.median(height)) < 0.001 and np.percentile(np.abs(height), 99) < 0.005


def test_the_projection_puts_the_principal_point_on_the_axis_under_each_renderers_convention():
    intr = camera_intrinsics(640, 480)
    for name in ("tiny", "egl"):
        r = renderer(name)
        m = np.array(projection_matrix(intr, sample_x=r.sample_x, sample_y=r.sample_y)).reshape(4, 4).T
        clip = m @ np.array([0.0, 0.0, -1.0, 1.0])        # a point on the optical axis, 1 m ahead
        ndc = clip[:2] / clip[3]
        assert ndc[0] == pytest.approx(2 * (intr.cx + r.sample_x) / intr.width - 1)
        assert ndc[1] == pytest.approx(1 - 2 * (intr.cy + r.sample_y) / intr.height)


def test_an_unknown_renderer_is_refused_naming_the_choices():
    with pytest.raises(ConfigError, match="tiny.*egl|egl.*tiny"):
        SimParams.with_overrides(renderer="vulkan")
    with pytest.raises(ValueError, match="allowed: tiny, egl"):
        renderer("vulkan")


def test_egl_renders_for_a_reader_on_another_thread():
    """The camera reads on perception's thread, not the one that built the world and owns the
    EGL context: the render is handed to the sim's GL thread (a direct call there crashed)."""
    import threading
    try:
        sim = make_sim(lab(OBJECTS), renderer="egl")
    except DriverUnavailable as exc:
        pytest.skip(f"no EGL here: {exc}")
    try:
        camera = SimCamera(sim, sim.clock)
        camera.open()
        frames, errors = [], []

        def reader():
            try:
                frames.extend(camera.read(1.0) for _ in range(2))
            except Exception as exc:  # surfaced by the assertion below
                errors.append(exc)
        worker = threading.Thread(target=reader)
        worker.start()
        worker.join(timeout=30.0)
        assert not errors and len(frames) == 2, errors
        assert np.isfinite(frames[-1].depth).mean() > 0.9 and frames[-1].color.std() > 5.0
    finally:
        sim.close()
    assert not sim.render_thread._thread.is_alive(), "close ends the GL thread"
