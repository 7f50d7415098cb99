"""Each fault knob, off by default, has the measured effect it promises.

These reproduce what broke the original robot's mapped navigation (odometry
drift, slipping wheels, frames lagging the pose, depth misregistered from
colour, noisy depth, lost frames), so robustness can be measured, not hoped for.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fetchd.sim_driver.base import SimBase
from fetchd.sim_driver.camera import SimCamera
from fetchd.sim_driver.head import SimHead
from fetchd.sim_driver.params import SimParams
from fetchd.sim_driver.truth import GroundTruth, relative_pose
from fetchd.sim_driver.world_spec import ObjectSpec

from .helpers import drive, lab, make_sim, wrap

SCENE = lab((ObjectSpec("cup_1", "cup", 4.2, 3.0, 0.0, 0.0), ObjectSpec("bottle_1", "bottle", 4.0, 2.6, 0.0, 0.0)))


def test_every_fault_is_off_by_default():
    params = SimParams.with_overrides()
    assert params.faults_active == []


def _drive_metre(**faults):
    sim = make_sim(lab(), **faults)
    try:
        base = SimBase(sim, sim.clock)
        base.open()
        truth = GroundTruth(sim)
        t0 = truth.robot_pose()
        drive(sim.clock, base, 0.25, 0.0, 4.0)
        moved = relative_pose(t0, truth.robot_pose())
        odo = base.odometry().pose
        return moved, (odo.x, odo.y, odo.theta)
    finally:
        sim.close()


def test_odometry_scale_error_reads_distance_long():
    moved, odo = _drive_metre(odom_scale_error=0.05)
    assert math.hypot(odo[0], odo[1]) / math.hypot(moved[0], moved[1]) == pytest.approx(1.05, abs=0.01)


def test_odometry_heading_drift_accumulates_per_metre():
    moved, odo = _drive_metre(odom_heading_drift_deg_per_m=5.0)
    drift = math.degrees(wrap(odo[2] - moved[2]))
    assert drift == pytest.approx(5.0 * math.hypot(moved[0], moved[1]), abs=0.5)


def test_wheel_slip_makes_odometry_disagree_with_the_truth():
    def error(moved, odo):
        return math.hypot(odo[0] - moved[0], odo[1] - moved[1]), abs(math.degrees(wrap(odo[2] - moved[2])))
    clean_pos, clean_head = error(*_drive_metre())
    slip_moved, slip_odo = _drive_metre(wheel_slip=0.3)
    slip_pos, slip_head = error(slip_moved, slip_odo)
    assert clean_pos < 0.02 and clean_head < 1.0
    assert slip_pos > 0.05 or slip_head > 3.0
    assert math.hypot(*slip_moved[:2]) < math.hypot(*slip_odo[:2]), "slipping wheels over-read the distance"


def _frames(n: int = 1, width: int = 160, height: int = 120, drive_speed: float = 0.0, **faults):
    sim = make_sim(SCENE, camera_width=width, camera_height=height, **faults)
    try:
        head, camera = SimHead(sim, sim.clock), SimCamera(sim, sim.clock)
        head.open()
        camera.open()
        head.set_target(0.0, -0.3, 10.0)
        if drive_speed:
            base = SimBase(sim, sim.clock)
            base.open()
            base.set_velocity(drive_speed, 0.0, 100.0)
        sim.clock.sleep_until(1.0)
        out = []
        for _ in range(n):
            frame = camera.read(5.0)
            out.append((frame, sim.clock.now()))
        return out, camera
    finally:
        sim.close()


def test_depth_noise_grows_with_range_squared_at_the_configured_std():
    (clean, _), = _frames()[0]
    (noisy, _), = _frames(depth_noise_std=0.01)[0]
    ok = np.isfinite(clean.depth) & np.isfinite(noisy.depth)
    z = clean.depth[ok].astype(np.float64)
    residual = (noisy.depth[ok] - clean.depth[ok]) / z ** 2
    assert np.std(residual) == pytest.approx(0.01, rel=0.1)
    assert abs(np.mean(residual)) < 0.001
    assert np.array_equal(clean.color, noisy.color), "noise is in depth only"


def test_misregistration_shifts_depth_against_colour():
    (clean, _), = _frames()[0]
    (shifted, _), = _frames(misregistration_px=4)[0]
    assert np.isnan(shifted.depth[:, :4]).all()
    w = clean.depth.shape[1]
    errors = {s: np.nanmean(np.abs(shifted.depth[:, s:] - clean.depth[:, :w - s])) for s in range(0, 8)}
    assert min(errors, key=errors.get) == 4 and errors[4] < 1e-6
    # read as registered, the cup's and bottle's edges take the depth of the wall behind them
    wrong = np.abs(shifted.depth[:, 4:] - clean.depth[:, 4:]) > 0.05
    assert wrong.sum() > 40, "a 4 px misregistration puts far depth on near objects' edges"


def test_camera_latency_delivers_late_with_truthful_stamps():
    """Frames arrive 200 ms after capture; each is exactly the view at its stamp."""
    clean, _ = _frames(n=3, drive_speed=0.25)
    late, _ = _frames(n=3, drive_speed=0.25, camera_latency_ms=200.0)
    for (frame, delivered) in late:
        assert delivered - frame.stamp == pytest.approx(0.2, abs=1.0 / 240 + 1e-9)
    by_stamp = {round(f.stamp, 6): f for f, _ in clean}
    matched = [f for f, _ in late if round(f.stamp, 6) in by_stamp]
    assert matched, "latency must not shift the capture grid"
    for frame in matched:
        twin = by_stamp[round(frame.stamp, 6)]
        assert np.array_equal(frame.color, twin.color)
        assert np.array_equal(frame.camera_pose, twin.camera_pose)
    # the robot kept moving while the frame was in flight: ~5 cm at 0.25 m/s


def test_dropped_frames_halve_the_rate_at_probability_one_half():
    frames, camera = _frames(n=40, drop_frame_prob=0.5)
    stamps = np.array([f.stamp for f, _ in frames])
    gaps = np.diff(stamps)
    assert np.mean(gaps) == pytest.approx(0.4, rel=0.25)
    assert np.allclose(np.round(stamps / 0.2) * 0.2, stamps, atol=1.0 / 240 + 1e-9), "stamps stay on the frame grid"
    assert camera.frames_dropped > 10 and camera.frames_rendered == 40
