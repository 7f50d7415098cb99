"""Device timestamps onto the daemon clock: a lower-envelope fit of receive time against device time.

Why: the pose buffer pairs each frame with the robot pose *at capture*. The
time a frame reaches the host is capture plus a transport delay that jitters
(USB, the driver's threads, the host's scheduler), so stamping a frame with
its receive time puts it tens of ms late, and differently late each frame —
the "camera frames lag the robot's true pose" failure of the original robot.
The camera's own timestamp is exact but on the camera's clock, which has an
unknown offset from the daemon clock and runs a few ppm fast or slow.

The estimator keeps the offsets ``receive − device`` of recent frames (a
window of device time), takes the smallest offset in each of a few equal
slices of the window (the frames that were least delayed) and fits a line
through those minima — its slope the median of the pairwise slopes (Theil-Sen,
so a slice of frames all delayed by a USB hiccup cannot tilt it), placed so it
lies under all of them: the lower envelope. Its intercept is the clock offset plus the smallest transport
delay, its slope the drift; ``min_latency`` (the transport delay a frame can
never beat, if known) is subtracted. A device clock that steps (it went
backwards, or the offset fell by more than ``reset_after``, which no delay can
cause) restarts the estimate: a replugged camera restarts its clock.

The estimate works for every librealsense timestamp domain (hardware clock,
the host-mapped global time, system time): each is some clock with an offset
and a drift from the daemon's.
"""

from __future__ import annotations

import collections
import math

import numpy as np


class ClockSync:
    """Maps device timestamps (seconds) to capture times on the daemon clock."""

    def __init__(self, window: float = 30.0, slices: int = 15, min_latency: float = 0.0,
                 reset_after: float = 0.5) -> None:
        if not (math.isfinite(window) and window > 0):
            raise ValueError(f"window must be a positive number of seconds, got {window!r}")
        if not (isinstance(slices, int) and slices >= 2):
            raise ValueError(f"slices must be an integer >= 2, got {slices!r}")
        if not (math.isfinite(min_latency) and min_latency >= 0):
            raise ValueError(f"min_latency must be a number of seconds >= 0, got {min_latency!r}")
        if not (math.isfinite(reset_after) and reset_after > 0):
            raise ValueError(f"reset_after must be a positive number of seconds, got {reset_after!r}")
        self.window = float(window)
        self.slices = slices
        self.min_latency = float(min_latency)
        self.reset_after = float(reset_after)
        self._samples: collections.deque[tuple[float, float]] = collections.deque()  # (device, offset)
        self._fit: tuple[float, float, float] | None = None  # (device_ref, offset at ref, drift)
        self.resets = 0

    # -- the model ---------------------------------------------------------------------------

    @property
    def ready(self) -> bool:
        return self._fit is not None

    @property
    def offset(self) -> float:
        """Daemon time minus device time at the newest sample (seconds, min latency included)."""
        if self._fit is None:
            raise ValueError("no timestamps observed yet")
        ref, off, drift = self._fit
        newest = self._samples[-1][0]
        return off + drift * (newest - ref) - self.min_latency

    @property
    def drift(self) -> float:
        """How fast the offset grows per second of device time (dimensionless; 1e-6 is 1 ppm)."""
        if self._fit is None:
            raise ValueError("no timestamps observed yet")
        return self._fit[2]

    def to_daemon(self, device_time: float) -> float:
        """The capture time on the daemon clock of a frame stamped ``device_time`` by the device."""
        if self._fit is None:
            raise ValueError("no timestamps observed yet")
        ref, off, drift = self._fit
        return device_time + off + drift * (device_time - ref) - self.min_latency

    # -- feeding it --------------------------------------------------------------------------

    def observe(self, device_time: float, received: float) -> float:
        """Add one frame (device stamp, daemon receive time); its capture time on the daemon clock.

        The result is never later than ``received``: a frame cannot be captured
        after it arrived.
        """
        if not (math.isfinite(device_time) and math.isfinite(received)):
            raise ValueError(f"timestamps must be finite, got device {device_time!r}, "
                             f"received {received!r}")
        offset = received - device_time
        if self._samples and self._stepped(device_time, offset):
            self.reset()
            self.resets += 1
        self._samples.append((device_time, offset))
        while self._samples[0][0] < device_time - self.window:
            self._samples.popleft()
        self._fit = self._envelope()
        return min(self.to_daemon(device_time), received)

    def reset(self) -> None:
        """Forget every sample (the device's clock restarted)."""
        self._samples.clear()
        self._fit = None

    def _stepped(self, device_time: float, offset: float) -> bool:
        """Did the device clock step? Backwards in time, or an offset no delay can explain."""
        if device_time < self._samples[-1][0]:
            return True
        ref, off, drift = self._fit
        return offset < off + drift * (device_time - ref) - self.reset_after

    def _envelope(self) -> tuple[float, float, float]:
        """(reference device time, offset there, drift) of the line under the slices' minima."""
        dev = np.fromiter((s[0] for s in self._samples), float, len(self._samples))
        off = np.fromiter((s[1] for s in self._samples), float, len(self._samples))
        ref = float(dev[-1])
        span = float(dev[-1] - dev[0])
        if span <= 0.0:
            return ref, float(off.min()), 0.0
        edges = np.minimum(((dev - dev[0]) / span * self.slices).astype(int), self.slices - 1)
        order = np.lexsort((off, edges))                 # by slice, then offset
        _, first = np.unique(edges[order], return_index=True)
        best = order[first]                              # each slice's least-delayed frame
        t = dev[best] - ref
        o = off[best]
        if len(t) < 3:
            return ref, float(o.min()), 0.0
        i, j = np.triu_indices(len(t), 1)
        drift = float(np.median((o[j] - o[i]) / (t[j] - t[i])))  # Theil-Sen: a stuck slice can't tilt it
        intercept = float(np.min(o - drift * t))                 # the line under every minimum
        return ref, intercept, drift
