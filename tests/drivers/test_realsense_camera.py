"""The realsense driver over the librealsense software-device emulator (synthetic scene).

The camera runs in real time (librealsense's threads do not wait for a manual
clock), so these tests use the monotonic clock and wait on conditions with
timeouts, never on a fixed sleep.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from fetchd.clock import MonotonicClock
from fetchd.drivers.realsense.device_watch import DeviceWatch
from fetchd.drivers.realsense.provider import RealSenseProvider
from fetchd.drivers.registry import load_provider_class
from fetchd.drivers.types import FaultCode, HealthState
from fetchd.errors import DriverError, DriverTimeout
from fetchd.hil.realsense_emulator import RealSenseEmulator
from fetchd.hil.realsense_source import SyntheticSource

W, H, FPS = 320, 240, 30


def wait_until(predicate, timeout: float = 5.0) -> bool:
    """Poll ``predicate`` until true or ``timeout`` s passed (an event wait, not a fixed sleep)."""
    tick = threading.Event()
    for _ in range(int(timeout / 0.01)):
        if predicate():
            return True
        tick.wait(0.01)
    return predicate()


@pytest.fixture
def make():
    """``make(**realsense_keys)`` -> (emulator, new-camera function, clock); all closed afterwards.

    ``hfov_deg`` is the synthetic source's field of view, the rest ``[realsense]`` keys.
    """
    built = []

    def build(hfov_deg: float = 55.0, **extra):
        clock = MonotonicClock()
        emulator = RealSenseEmulator(SyntheticSource(clock, W, H, FPS, hfov_deg=hfov_deg))
        config = {"realsense": {"serial": emulator.serial, "width": W, "height": H, "fps": FPS, **extra}}
        provider = RealSenseProvider(config, context_factory=emulator.context, on_close=emulator.close)
        cameras = []

        def camera():
            cam = provider.create("camera", clock)
            cameras.append(cam)
            return cam

        built.append((provider, cameras))
        return emulator, camera, clock

    yield build
    for provider, cameras in built:
        for cam in cameras:
            cam.close()
        provider.close()


@pytest.fixture
def rig(make):
    return make()


def test_the_registry_resolves_the_driver_name():
    assert load_provider_class("realsense") is RealSenseProvider
    with pytest.raises(ValueError, match="no device 'base'; it provides: camera"):
        RealSenseProvider({}).create("base", MonotonicClock())


def test_a_serial_that_is_not_connected_names_it_and_lists_the_connected_ones(rig):
    emulator, _, clock = rig
    provider = RealSenseProvider({"realsense": {"serial": "123456789", "width": W, "height": H,
                                                "fps": FPS}}, context_factory=emulator.context)
    camera = provider.create("camera", clock)
    with pytest.raises(DriverError, match=r"serial '123456789' is not connected; connected cameras: "
                                          r"EMU0001 \(Intel RealSense D435 \(emulated\)\)"):
        camera.open()
    assert camera.health().state is HealthState.FAULT


def test_a_resolution_the_camera_cannot_stream_is_a_clear_error(rig):
    emulator, _, clock = rig
    provider = RealSenseProvider({"realsense": {"width": 640, "height": 480, "fps": FPS}},
                                 context_factory=emulator.context)
    with pytest.raises(DriverError, match=r"EMU0001: cannot stream colour RGB8 and depth Z16 at "
                                          r"640x480 30 fps"):
        provider.create("camera", clock).open()


def test_intrinsics_come_from_the_devices_colour_stream(make):
    emulator, camera, _ = make(hfov_deg=70.0)
    cam = camera()
    nominal = cam.intrinsics
    cam.open()
    want = emulator.color_intrinsics
    assert cam.intrinsics.fx == pytest.approx(want.fx, rel=1e-6) and cam.intrinsics.fx != nominal.fx
    assert (cam.intrinsics.cx, cam.intrinsics.cy) == pytest.approx((want.cx, want.cy))
    frame = cam.read(3.0)
    assert frame.intrinsics == cam.intrinsics
    assert cam.serial == "EMU0001"


def test_frames_carry_metres_with_nan_for_no_return_and_the_mount_pose(rig):
    emulator, camera, _ = rig
    cam = camera()
    cam.open()
    frame = cam.read(3.0)
    frame.validate()
    assert frame.depth.dtype == np.float32 and frame.color.dtype == np.uint8
    assert np.isnan(frame.depth).any(), "the strip the depth sensor cannot see has no return"
    source_depth = emulator.source.images[1]
    both = np.isfinite(frame.depth) & np.isfinite(source_depth)
    assert np.median(np.abs(frame.depth[both] - source_depth[both])) < 1e-3
    assert np.array_equal(frame.color, emulator.source.images[0])
    rot = frame.camera_pose[:3, :3]
    assert np.allclose(rot @ rot.T, np.eye(3)) and frame.camera_pose[2, 3] > 0.2
    with pytest.raises(ValueError):
        frame.depth[0, 0] = 1.0          # frames are shared read-only


def test_a_pose_source_sets_each_frames_camera_pose(rig):
    _, camera, _ = rig
    cam = camera()
    seen = []

    def pose_at(stamp):
        seen.append(stamp)
        pose = np.eye(4)
        pose[0, 3] = 0.1
        return pose

    cam.set_pose_source(pose_at)
    cam.open()
    frame = cam.read(3.0)
    assert frame.camera_pose[0, 3] == 0.1 and frame.stamp in seen


def test_stamps_are_capture_times_on_the_daemon_clock_not_the_device_clock(rig):
    emulator, camera, _ = rig
    cam = camera()
    cam.open()
    frames = [cam.read(3.0) for _ in range(60)]
    injected = emulator.injections()
    source = np.array([i.stamp for i in injected])
    errors = np.array([np.min(np.abs(source - f.stamp)) for f in frames])
    # the device clock starts at 12.5 s and runs 40 ppm fast; the daemon clock is far from it
    assert abs(emulator.device_time(injected[-1].stamp) - injected[-1].stamp) > 100.0
    # mapped back to the source's capture stamps to within the path's least delay so far (the
    # estimator's precision is measured in test_realsense_clock_sync; this box is loaded)
    assert errors.max() < 0.05, errors
    assert np.median(errors[-20:]) < 0.010, errors
    assert all(b.stamp > a.stamp for a, b in zip(frames, frames[1:]))
    assert cam.newest_stamp() >= frames[-1].stamp


def test_a_slow_reader_loses_the_oldest_frames_not_the_newest(make):
    _, camera, _ = make(queue=2)
    cam = camera()
    cam.open()
    first = cam.read(3.0)
    assert wait_until(lambda: cam.dropped >= 3)
    a, b = cam.read(1.0), cam.read(1.0)
    assert a.seq > first.seq + 3 and b.seq == a.seq + 1
    assert cam.newest_stamp() >= b.stamp


def test_read_times_out_with_driver_timeout_when_frames_stop(rig):
    emulator, camera, clock = rig
    cam = camera()
    cam.open()
    cam.read(3.0)
    emulator.pause()
    while True:                          # drain what was queued before the pause
        try:
            cam.read(0.2)
        except DriverTimeout as exc:
            assert "EMU0001: no new frame within 0.200 s" in str(exc)
            break
    start = clock.now()
    with pytest.raises(DriverTimeout):
        cam.read(0.15)
    assert clock.now() - start >= 0.15
    with pytest.raises(ValueError, match="finite number of seconds"):
        cam.read(float("nan"))


def test_frames_that_stop_are_a_stale_fault_and_recover(make):
    emulator, camera, _ = make(frame_timeout=0.3)
    cam = camera()
    cam.open()
    cam.read(3.0)
    assert wait_until(lambda: cam.health().state is HealthState.OK)
    emulator.pause()
    assert wait_until(lambda: cam.health().state is HealthState.FAULT)
    health = cam.health()
    assert health.code is FaultCode.STALE and "EMU0001: no frame for over 0.3 s" in health.reason
    emulator.resume()
    assert wait_until(lambda: cam.health().state is HealthState.OK)


def test_unplug_is_a_fault_naming_the_serial_and_replug_recovers(make):
    emulator, camera, _ = make(frame_timeout=0.3)
    cam = camera()
    cam.open()
    before = cam.read(3.0)
    emulator.unplug()
    assert wait_until(lambda: "disconnected" in cam.health().reason)
    health = cam.health()
    assert health.state is HealthState.FAULT and health.code is FaultCode.DEVICE_ERROR
    assert "RealSense EMU0001 disconnected" in health.reason
    stuck = cam.newest_stamp()
    emulator.replug()
    assert wait_until(lambda: cam.health().state is HealthState.OK)
    assert cam.reconnects == 1
    while True:                          # frames from before the unplug may still be queued
        frame = cam.read(3.0)
        if frame.stamp > stuck:
            break
    assert frame.seq > before.seq
    injected = np.array([i.stamp for i in emulator.injections()])
    assert np.min(np.abs(injected - frame.stamp)) < 0.05, "the restarted device clock is mapped again"


def test_close_is_idempotent_and_stops_reading(rig):
    _, camera, _ = rig
    cam = camera()
    cam.open()
    cam.read(3.0)
    cam.close()
    cam.close()
    assert cam.newest_stamp() is None
    with pytest.raises(DriverError, match="not open"):
        cam.read(0.1)
    cam.open()                           # and opens again on the same device
    cam.read(3.0)


class _Info:
    def __init__(self, removed):
        self.removed = removed

    def was_removed(self, device):
        return device in self.removed


class _Ctx:
    """Just enough of an rs.context to drive DeviceWatch's callback by hand."""

    def __init__(self):
        self.callback = None

    def set_devices_changed_callback(self, cb):
        self.callback = cb

    def query_devices(self):
        return []


def test_the_devices_changed_callback_reports_the_watched_device_removed():
    ctx = _Ctx()
    watch = DeviceWatch(ctx)
    device = object()
    watch.watch(device)
    seen = watch.changes
    ctx.callback(_Info(removed=[object()]))
    assert watch.wait_for_change(seen, 0.0) and not watch.take_removed()
    ctx.callback(_Info(removed=[device]))
    assert watch.take_removed() and not watch.take_removed()
    with pytest.raises(DriverError, match="no RealSense camera is connected; connected cameras: none"):
        watch.find("")
    watch.close()
    assert ctx.callback is not None and ctx.callback(_Info([device])) is None
