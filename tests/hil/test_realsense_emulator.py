"""The RealSense emulator: the synthetic source, the depth warp, and rs.align really undoing it."""

from __future__ import annotations

import threading

import numpy as np
import pyrealsense2 as rs
import pytest

from fetchd.clock import ManualClock, MonotonicClock
from fetchd.drivers.realsense.provider import RealSenseProvider
from fetchd.hil.realsense_emulator import EmulatedContext, RealSenseEmulator
from fetchd.hil.realsense_source import Box, FrameSource, SyntheticSource
from fetchd.hil.realsense_warp import to_z16, warp_depth

W, H = 320, 240
BASELINE = np.array([-0.015, 0.0, 0.0])        # the emulator's depth -> colour translation


def wait_until(predicate, timeout: float = 5.0) -> bool:
    tick = threading.Event()
    for _ in range(int(timeout / 0.01)):
        if predicate():
            return True
        tick.wait(0.01)
    return predicate()


# -- the synthetic source ------------------------------------------------------------------------

def test_the_synthetic_source_is_deterministic_and_sees_floor_and_box():
    a = SyntheticSource(ManualClock(5.0), W, H, 15)
    b = SyntheticSource(ManualClock(9.0), W, H, 15)
    assert isinstance(a, FrameSource)
    (rgb, depth), (rgb_b, depth_b) = a.images, b.images
    assert np.array_equal(rgb, rgb_b) and np.array_equal(depth, depth_b, equal_nan=True)
    assert rgb.shape == (H, W, 3) and depth.dtype == np.float32
    # the box stands 0.2 m proud of the floor: its pixels are nearer than the floor around them
    red = (rgb[..., 0] > 100) & (rgb[..., 1] < 50)
    assert 0.05 < red.mean() < 0.5
    centre = depth[H // 2, W // 2]
    assert 0.6 < centre < 1.0, "the optical axis meets the box near 0.8-0.95 m"
    # floor pixels back-project onto z = 0 in the base frame
    intr, pose = a.intrinsics, a.pose
    v, u = np.nonzero(~red & np.isfinite(depth))
    z = depth[v, u].astype(float)
    pts = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z])
    world = pose[:3, :3] @ pts + pose[:3, 3:4]
    assert np.abs(world[2]).max() < 1e-4


def test_the_synthetic_source_paces_on_its_clock_and_skips_a_backlog():
    clock = ManualClock(100.0)
    src = SyntheticSource(clock, 64, 48, 10)
    stamps = [src.next_frame(1.0).stamp for _ in range(3)]
    assert stamps == pytest.approx([100.0, 100.1, 100.2]) and clock.now() == pytest.approx(100.2)
    assert src.next_frame(0.05) is None and clock.now() == pytest.approx(100.25)
    clock.advance(1.0)                     # nobody asked for a second: resume at the frame due now
    assert src.next_frame(1.0).stamp == pytest.approx(101.3)
    with pytest.raises(ValueError, match=r"fps must be an integer in \[1, 90\]"):
        SyntheticSource(clock, 64, 48, 0)


# -- the warp ------------------------------------------------------------------------------------

def test_warping_there_and_back_returns_the_source_depth():
    src = SyntheticSource(ManualClock(), W, H, 15)
    depth = src.images[1]
    intr = src.intrinsics
    there = warp_depth(depth, intr, intr, np.eye(3), BASELINE)
    back = warp_depth(there, intr, intr, np.eye(3), -BASELINE)
    assert not np.allclose(np.nan_to_num(there), np.nan_to_num(depth)), "the warp moved nothing"
    both = np.isfinite(back) & np.isfinite(depth)
    assert both.mean() > 0.97
    assert np.percentile(np.abs(back[both] - depth[both]), 99) < 1e-3
    # the depth sensor sits left of the colour camera: everything it sees is shifted right, so its
    # first columns see what the colour camera did not (unknown), and the last ones are all known
    near_shift = intr.fx * 0.015 / np.nanmin(depth)       # px, at the nearest floor (bottom row)
    assert np.isnan(there[:, 0]).all() and np.isnan(there[-1, : int(near_shift) - 1]).all()
    assert np.isfinite(there[:, -3:]).all()
    with pytest.raises(ValueError, match="depth must be 240x320"):
        warp_depth(depth[:10], intr, intr, np.eye(3), BASELINE)


def test_z16_is_millimetres_with_zero_for_no_return():
    z = to_z16(np.array([[0.5, np.nan, 70.0, 1.2344]], dtype=np.float32), 0.001)
    assert z.dtype == np.uint16 and z.tolist() == [[500, 0, 65535, 1234]]


# -- the device ----------------------------------------------------------------------------------

def _box_mask(depth: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Pixels nearer than the bare floor by 5 cm or more: the box's silhouette."""
    return np.isfinite(depth) & (depth < floor - 0.05)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


@pytest.fixture
def streaming():
    clock = MonotonicClock()
    src = SyntheticSource(clock, W, H, 30)
    emulator = RealSenseEmulator(src)
    provider = RealSenseProvider({"realsense": {"width": W, "height": H, "fps": 30}},
                                 context_factory=emulator.context, on_close=emulator.close)
    camera = provider.create("camera", clock)
    camera.open()
    yield emulator, camera, src
    camera.close()
    provider.close()


def test_the_drivers_align_maps_the_depth_sensors_view_back_onto_colour(streaming):
    emulator, camera, src = streaming
    frame = camera.read(3.0)
    depth = src.images[1]
    floor = SyntheticSource(ManualClock(), W, H, 30, box=_no_box()).images[1]
    warped = warp_depth(depth, src.intrinsics, emulator.depth_intrinsics,
                        emulator.depth_to_color_rotation, emulator.depth_to_color_translation)
    # what the depth sensor sees is visibly displaced from the colour view ...
    assert _iou(_box_mask(warped, floor), _box_mask(depth, floor)) < 0.95
    # ... and what the driver returns lands back on it
    assert _iou(_box_mask(frame.depth, floor), _box_mask(depth, floor)) > 0.97
    both = np.isfinite(frame.depth) & np.isfinite(depth)
    err = np.abs(frame.depth[both] - depth[both])
    assert np.median(err) < 1e-3
    # rs.align fills a colour pixel from the depth pixel covering it: off by at most a pixel's
    # worth of depth where the floor recedes fast; within 1.5 % of the range almost everywhere
    assert (err <= np.maximum(0.005, 0.015 * depth[both])).mean() > 0.97
    assert both.sum() > 0.9 * np.isfinite(depth).sum()


def _no_box():
    return Box(x0=50.0, x1=51.0, y0=50.0, y1=51.0, height=0.1)


def test_the_emulated_context_enumerates_only_the_emulator_and_keeps_it(streaming):
    emulator, camera, _ = streaming
    ctx = emulator.context()
    assert isinstance(ctx, EmulatedContext)
    serials = [d.get_info(rs.camera_info.serial_number) for d in ctx.query_devices()]
    assert serials == ["EMU0001"]


def test_pause_stops_the_wire_and_resume_restarts_it(streaming):
    emulator, camera, _ = streaming
    camera.read(3.0)
    emulator.pause()
    paused_at = emulator.injected
    assert not wait_until(lambda: emulator.injected > paused_at + 1, timeout=0.3)
    emulator.resume()
    assert wait_until(lambda: emulator.injected > paused_at + 3)


def test_the_device_clock_has_its_own_offset_and_drift_and_restarts_on_replug():
    emulator = RealSenseEmulator(SyntheticSource(MonotonicClock(), 64, 48, 10))
    try:
        assert wait_until(lambda: emulator.injected >= 2)
        emulator.pause()
        first = emulator.injections()[0]
        with emulator._cond:
            t0 = emulator.device_time(first.stamp)
            t1 = emulator.device_time(first.stamp + 100.0)
        assert t0 == pytest.approx(12.5)
        assert t1 - t0 == pytest.approx(100.0 * (1 + 40e-6), abs=1e-9)
        emulator.unplug()
        assert emulator.context().query_devices().size() == 0
        emulator.replug()
        assert [d.get_info(rs.camera_info.serial_number)
                for d in emulator.context().query_devices()] == ["EMU0001"]
    finally:
        emulator.close()


def test_frame_latency_through_the_whole_path_is_measured():
    from fetchd.hil.realsense_latency import synthetic_frame_latency

    report = synthetic_frame_latency(frames=15, width=W, height=H, fps=30)
    assert report.frames + report.unmatched == 15 and report.unmatched == 0
    assert 0.0 < report.p50 <= report.p99 <= report.max < 1.0
    assert set(report.to_dict()) == {"frames", "p50_ms", "p99_ms", "max_ms", "unmatched"}
