"""Injected time sources.

All of fetchd reads time through a :class:`Clock` so that the control loop can run
on the wall's monotonic clock on the robot, in lockstep with physics in the
simulator (where *sleeping* means *stepping the world*), and on a manual clock in
tests, where time only moves when the test says so. Nothing in fetchd calls
``time.monotonic()`` or ``time.sleep()`` directly on a control path.
"""

from __future__ import annotations

import threading
import time
from abc import ABC, abstractmethod


class Clock(ABC):
    """A monotonic time source in seconds that can also wait until a given time."""

    @abstractmethod
    def now(self) -> float:
        """Current time in seconds (monotonic; the epoch is arbitrary)."""

    @abstractmethod
    def sleep_until(self, t: float) -> None:
        """Return once ``now() >= t`` (immediately if that is already so)."""

    #: True when time advances on its own (wall clock); False for lockstep clocks
    #: whose time advances only when ``sleep_until`` is called.
    realtime: bool = True


class MonotonicClock(Clock):
    """The host's monotonic clock; ``sleep_until`` sleeps on absolute deadlines."""

    realtime = True

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        while True:
            remaining = t - time.monotonic()
            if remaining <= 0:
                return
            time.sleep(remaining)


class ManualClock(Clock):
    """A clock that moves only when told; ``sleep_until`` jumps straight to ``t``.

    Used by tests and by lockstep runs. Thread-safe: other threads may read
    ``now()`` while one thread advances it. ``on_advance`` callbacks run after each
    advance (the simulator hooks physics stepping there).
    """

    realtime = False

    def __init__(self, start: float = 0.0) -> None:
        self._t = float(start)
        self._lock = threading.Lock()

    def now(self) -> float:
        with self._lock:
            return self._t

    def advance(self, dt: float) -> float:
        if dt < 0:
            raise ValueError(f"cannot move a clock backwards (dt={dt})")
        with self._lock:
            self._t += dt
            return self._t

    def set(self, t: float) -> None:
        with self._lock:
            if t < self._t:
                raise ValueError(f"cannot move a clock backwards ({self._t} -> {t})")
            self._t = float(t)

    def sleep_until(self, t: float) -> None:
        with self._lock:
            if t > self._t:
                self._t = float(t)
