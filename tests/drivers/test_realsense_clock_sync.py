"""The RealSense clock estimator on synthetic timestamps with a known offset, drift and jitter."""

from __future__ import annotations

import numpy as np
import pytest

from fetchd.drivers.realsense.clock_sync import ClockSync

FPS = 30.0


def timeline(seconds, offset, drift, min_delay, mean_extra, seed=7):
    """(device stamps, daemon capture times, daemon receive times) of a camera at FPS.

    At the first frame the daemon clock is ``offset`` ahead of the device's; the
    device clock runs ``drift`` fast; each frame arrives ``min_delay`` plus an
    exponentially distributed extra delay after its capture.
    """
    rng = np.random.default_rng(seed)
    capture = 1000.0 + np.arange(int(seconds * FPS)) / FPS
    device = (capture - capture[0]) * (1.0 + drift) + capture[0] - offset
    received = capture + min_delay + rng.exponential(mean_extra, capture.size)
    return device, capture, received


def run(sync, device, received):
    return np.array([sync.observe(d, r) for d, r in zip(device, received)])


def test_capture_stamps_recover_offset_drift_and_ignore_jitter():
    offset, drift = 1234.5, 80e-6
    device, capture, received = timeline(90.0, offset, drift, min_delay=0.004, mean_extra=0.006)
    sync = ClockSync(window=30.0, min_latency=0.004)
    stamps = run(sync, device, received)
    settled = slice(int(3 * FPS), None)
    err = stamps[settled] - capture[settled]
    # receive times are 4-40 ms late; the estimate is within a millisecond of the truth
    assert np.abs(received[settled] - capture[settled]).mean() > 0.009
    assert np.abs(err).max() < 1.0e-3, np.abs(err).max()
    assert np.abs(err).mean() < 0.3e-3
    # the device runs 80 ppm fast, so the offset daemon - device shrinks by 80 us per second
    assert sync.drift == pytest.approx(-drift / (1 + drift), abs=8e-6)
    assert sync.offset == pytest.approx(capture[-1] - device[-1], abs=1e-3)


def test_stamps_never_follow_receive_time_and_only_increase():
    device, capture, received = timeline(20.0, 50.0, -30e-6, min_delay=0.002, mean_extra=0.02, seed=3)
    sync = ClockSync(window=10.0)
    stamps = run(sync, device, received)
    assert np.all(stamps <= received)
    assert np.all(np.diff(stamps) > 0)


def test_without_min_latency_the_stamp_is_late_by_exactly_that():
    device, capture, received = timeline(40.0, 7.0, 0.0, min_delay=0.010, mean_extra=0.003, seed=11)
    stamps = run(ClockSync(window=20.0), device, received)
    late = stamps[int(3 * FPS):] - capture[int(3 * FPS):]
    assert np.median(late) == pytest.approx(0.010, abs=0.5e-3)


def test_a_restarted_device_clock_resets_the_estimate():
    device, capture, received = timeline(20.0, 300.0, 20e-6, min_delay=0.003, mean_extra=0.004)
    sync = ClockSync(window=10.0, min_latency=0.003)
    run(sync, device, received)
    # replugged: the camera's clock starts again near zero, the daemon's goes on
    device2 = device - device[0] + 0.1
    capture2, received2 = capture + 25.0, received + 25.0
    stamps = run(sync, device2, received2)
    assert sync.resets == 1
    assert np.abs(stamps[int(FPS):] - capture2[int(FPS):]).max() < 1.5e-3


def test_a_delayed_burst_does_not_reset_or_drag_the_estimate():
    device, capture, received = timeline(30.0, 10.0, 0.0, min_delay=0.003, mean_extra=0.002)
    received = received.copy()
    received[300:330] += 0.8          # a second of frames stuck in a USB hiccup
    sync = ClockSync(window=10.0, min_latency=0.003)
    stamps = run(sync, device, received)
    assert sync.resets == 0
    assert np.abs(stamps[90:] - capture[90:]).max() < 1.5e-3


def test_bad_arguments_are_refused_with_what_is_allowed():
    with pytest.raises(ValueError, match="window must be a positive"):
        ClockSync(window=0.0)
    with pytest.raises(ValueError, match="slices must be an integer >= 2"):
        ClockSync(slices=1)
    sync = ClockSync()
    with pytest.raises(ValueError, match="no timestamps observed"):
        sync.to_daemon(1.0)
    with pytest.raises(ValueError, match="must be finite"):
        sync.observe(float("nan"), 1.0)
