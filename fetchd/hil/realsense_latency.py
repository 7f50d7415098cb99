"""Frame latency through the RealSense path: source -> emulator -> librealsense -> driver -> read().

Why measure it here: the pose buffer's lookups, the follower's reaction and
the stale-camera budget all assume a frame reaches perception soon after its
capture; this is the number that says how soon, for the real driver code on
the emulated wire. The HIL bench calls :func:`frame_latency` on its own rig
(the simulator's camera as the source) or :func:`synthetic_frame_latency`.

A frame read is matched to the injection it came from by stamp: the driver
maps the device clock back onto the daemon clock, the source stamps on that
same clock, and frames are a whole period apart, so the nearest injection
within half a period is the one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..clock import Clock, MonotonicClock
from ..drivers.interfaces import Camera
from .realsense_emulator import RealSenseEmulator


@dataclass(frozen=True)
class LatencyReport:
    """Seconds from the source producing a frame to ``read()`` returning it."""

    frames: int
    p50: float
    p99: float
    max: float
    unmatched: int

    def to_dict(self) -> dict:
        return {"frames": self.frames, "p50_ms": self.p50 * 1e3, "p99_ms": self.p99 * 1e3,
                "max_ms": self.max * 1e3, "unmatched": self.unmatched}


def frame_latency(camera: Camera, emulator: RealSenseEmulator, clock: Clock, frames: int = 100,
                  timeout: float = 2.0) -> LatencyReport:
    """Read ``frames`` frames from an open ``camera`` streaming from ``emulator``; their latency.

    ``clock`` must be the clock both the camera and the emulator's source run on.
    """
    if frames < 1:
        raise ValueError(f"frames must be at least 1, got {frames}")
    half_period = 0.5 / emulator.fps
    returned: list[tuple[float, float]] = []
    for _ in range(frames):
        frame = camera.read(timeout)
        returned.append((frame.stamp, clock.now()))
    injected = emulator.injections()
    stamps = np.array([i.stamp for i in injected])
    produced = np.array([i.produced for i in injected])
    latencies, unmatched = [], 0
    for stamp, at in returned:
        j = int(np.argmin(np.abs(stamps - stamp))) if stamps.size else -1
        if j < 0 or abs(stamps[j] - stamp) > half_period:
            unmatched += 1
            continue
        latencies.append(at - produced[j])
    if not latencies:
        raise RuntimeError(f"none of {frames} frames read matched an injected frame by stamp "
                           "(are the camera and the source on the same clock?)")
    lat = np.array(latencies)
    return LatencyReport(len(lat), float(np.percentile(lat, 50)), float(np.percentile(lat, 99)),
                         float(lat.max()), unmatched)


def synthetic_frame_latency(frames: int = 100, width: int = 640, height: int = 480,
                            fps: int = 30, queue: int = 1) -> LatencyReport:
    """The latency of the whole path on the synthetic scene, on the host's monotonic clock."""
    from ..drivers.realsense.provider import RealSenseProvider
    from .realsense_source import SyntheticSource

    clock = MonotonicClock()
    emulator = RealSenseEmulator(SyntheticSource(clock, width, height, fps))
    config = {"realsense": {"serial": emulator.serial, "width": width, "height": height, "fps": fps,
                            "queue": queue}}
    provider = RealSenseProvider(config, context_factory=emulator.context, on_close=emulator.close)
    camera = provider.create("camera", clock)
    try:
        camera.open()
        camera.read(5.0)                   # the pipeline's start-up is not a frame's latency
        return frame_latency(camera, emulator, clock, frames)
    finally:
        camera.close()
        provider.close()
