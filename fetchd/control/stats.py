"""Rolling timing statistics for the control loop.

Kept as a bounded window of recent samples so that ``status`` reports how the
loop behaves *now* (p50, p99, max over the last few seconds), not an average
since boot that would hide a fresh regression. Recording is O(1) on the loop
thread; percentiles are computed by whoever asks (the socket thread).
"""

from __future__ import annotations

import threading
import time
from collections import deque

import numpy as np


class RollingStats:
    """Fixed-size window of float samples with percentile summaries."""

    def __init__(self, window: int = 1000) -> None:
        self._samples: deque[float] = deque(maxlen=window)
        self._lock = threading.Lock()
        self._max_ever = 0.0

    def add(self, value: float) -> None:
        with self._lock:
            self._samples.append(value)
            if value > self._max_ever:
                self._max_ever = value

    def summary(self) -> dict[str, float]:
        """p50, p99, mean and max of the window (zeros when empty), and the max since start."""
        with self._lock:
            data = np.fromiter(self._samples, dtype=float, count=len(self._samples))
            max_ever = self._max_ever
        if data.size == 0:
            return {"p50": 0.0, "p99": 0.0, "mean": 0.0, "max": 0.0, "max_ever": max_ever, "n": 0}
        p50, p99 = np.percentile(data, [50, 99])
        return {"p50": float(p50), "p99": float(p99), "mean": float(data.mean()), "max": float(data.max()),
                "max_ever": max_ever, "n": int(data.size)}


class LoopStats:
    """Per-tick period and execution time, plus tick and overrun counters."""

    def __init__(self, nominal_period: float, window: int = 1000) -> None:
        self.nominal_period = nominal_period
        self.period = RollingStats(window)        # actual start-to-start interval, s
        self.period_error = RollingStats(window)  # |actual - nominal|, s
        self.exec_time = RollingStats(window)     # tick body duration, s
        self.ticks = 0
        self.overruns = 0
        self._lock = threading.Lock()
        self._cached: tuple[float, dict] | None = None

    def record(self, period: float | None, exec_time: float) -> None:
        if period is not None:
            self.period.add(period)
            self.period_error.add(abs(period - self.nominal_period))
        self.exec_time.add(exec_time)
        with self._lock:
            self.ticks += 1

    def add_overruns(self, n: int) -> None:
        with self._lock:
            self.overruns += n

    def to_dict(self, max_age: float = 0.0) -> dict:
        """The ``loop`` block of ``status``: milliseconds, counters.

        ``max_age`` (wall seconds) lets frequent callers reuse a recent summary:
        percentiles over the window cost far more than a status reply should,
        and every cycle spent here is taken from the loop's interpreter time.
        """
        if max_age > 0 and self._cached is not None and time.monotonic() - self._cached[0] < max_age:
            return dict(self._cached[1])
        out = self._summarise()
        self._cached = (time.monotonic(), out)
        return dict(out)

    def _summarise(self) -> dict:
        per, err, exe = self.period.summary(), self.period_error.summary(), self.exec_time.summary()
        with self._lock:
            ticks, overruns = self.ticks, self.overruns
        ms = 1000.0
        return {
            "rate_hz": 1.0 / self.nominal_period,
            # ticks per second over the window: the true rate. A lockstep sim's loop ticks on
            # physics steps (240 Hz: 20.83 ms four times, then 16.67 ms), so the median period
            # (median_hz) reads 48 Hz while the loop keeps 50 on average.
            "measured_hz": (1.0 / per["mean"]) if per["mean"] > 0 else 0.0,
            "median_hz": (1.0 / per["p50"]) if per["p50"] > 0 else 0.0,
            "p50_ms": per["p50"] * ms, "p99_ms": per["p99"] * ms, "max_ms": per["max"] * ms,
            "period_error_p50_ms": err["p50"] * ms, "period_error_p99_ms": err["p99"] * ms,
            "period_error_max_ms": err["max"] * ms,
            "exec_p50_ms": exe["p50"] * ms, "exec_p99_ms": exe["p99"] * ms, "exec_max_ms": exe["max"] * ms,
            "ticks": ticks, "overruns": overruns,
        }
