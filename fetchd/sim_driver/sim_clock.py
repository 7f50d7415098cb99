"""The lockstep simulation clock: sleeping means stepping physics.

Sim time is ``steps / physics_hz``; it moves only when someone waits for it.
The control loop's ``sleep_until(next_deadline)`` steps the world at the fixed
physics rate until the deadline has passed, so the loop runs in lockstep with
physics and as fast as the CPU allows (or paced to the wall clock when
``pace_realtime`` is set).

Two kinds of waiters:

* the **pacer** — the thread that calls :meth:`sleep_until` (the control loop,
  or a test's main thread). It does the stepping.
* **passive waiters** — e.g. the camera's reader thread calling
  :meth:`wait_until`. While another live pacer exists they wait on a condition
  variable for time to pass; when nobody else is stepping (a test calling
  ``camera.read`` directly) they step the world themselves, so nothing can wait
  forever on a clock nobody advances.

**Holds** make frame capture exact and deterministic: the camera registers a
hold at its next capture time; the pacer stops stepping as soon as sim time
reaches a hold and waits until the hold is released (after the render). So a
frame is always rendered at the first physics step at or after its capture
time, whatever the thread scheduling. A hold left by a dead reader is dropped
after :data:`HOLD_WALL_TIMEOUT` seconds of wall time so it cannot wedge the
loop.

**The pybullet lock.** pybullet is not thread-safe. ``lock`` (a re-entrant lock
shared with :class:`~.engine.Simulation`) is held around every pybullet call:
each physics step here, and every query, command and render in the devices.
Renders and steps therefore exclude each other, which is also what makes the
frame-capture time exact.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Callable

from ..clock import Clock

log = logging.getLogger(__name__)

HOLD_WALL_TIMEOUT = 5.0
_EPS = 1e-9


class SimClock(Clock):
    """Sim time in physics steps; ``sleep_until`` steps the world (see module doc)."""

    realtime = False

    def __init__(self, physics_hz: float, lock: threading.RLock, step: Callable[[], None],
                 pace_realtime: bool = False) -> None:
        if not (math.isfinite(physics_hz) and physics_hz > 0):
            raise ValueError(f"physics_hz must be positive, got {physics_hz!r}")
        self.physics_hz = float(physics_hz)
        self.dt = 1.0 / self.physics_hz
        self.lock = lock
        self._step_fn = step
        self.pace_realtime = pace_realtime
        self._steps = 0
        self._cond = threading.Condition(threading.Lock())
        self._holds: list[float] = []
        self._waiting: list[float] = []     # targets of passive waiters (woken when one is due)
        self._pacer: threading.Thread | None = None
        self._wall0: float | None = None
        self._sim0 = 0.0
        self.closed = False

    # -- reading ---------------------------------------------------------------------
    def now(self) -> float:
        return self._steps * self.dt

    @property
    def steps(self) -> int:
        return self._steps

    # -- advancing --------------------------------------------------------------------
    def sleep_until(self, t: float) -> None:
        """Step physics until ``now() >= t``; the calling thread becomes the pacer."""
        self._pacer = threading.current_thread()
        self._advance_to(t)

    def advance(self, dt: float) -> float:
        """Step for ``dt`` seconds of sim time from now (tests and scripts)."""
        self.sleep_until(self.now() + dt)
        return self.now()

    def wait_until(self, t: float, wall_timeout: float = 10.0) -> bool:
        """Wait for ``now() >= t`` without taking over pacing from another thread.

        Steps the world itself when no other live thread is pacing. Returns False
        if time did not reach ``t`` because the clock stopped moving for
        ``wall_timeout`` seconds of wall time (nobody stepping) or was closed.
        """
        me = threading.current_thread()
        seen, last_change = self._steps, time.monotonic()
        while self.now() < t - _EPS:
            pacer = self._pacer
            if self.closed:
                return False
            if pacer is None or pacer is me or not pacer.is_alive():
                self._advance_to(t)
                return self.now() >= t - _EPS
            with self._cond:
                self._waiting.append(t)
                try:
                    if self.now() < t - _EPS:
                        self._cond.wait(timeout=0.05)
                finally:
                    self._waiting.remove(t)
            if self._steps != seen:
                seen, last_change = self._steps, time.monotonic()
            elif time.monotonic() - last_change > wall_timeout:
                return False
        return True

    def release_pacer(self) -> None:
        """Forget the pacer (its owner stopped pacing); waiters then step for themselves."""
        self._pacer = None
        with self._cond:
            self._cond.notify_all()

    # -- holds ------------------------------------------------------------------------
    def add_hold(self, t: float) -> None:
        """Stop stepping once sim time reaches ``t`` until :meth:`release_hold` (frame capture)."""
        with self._cond:
            self._holds.append(t)

    def release_hold(self, t: float) -> None:
        with self._cond:
            try:
                self._holds.remove(t)
            except ValueError:
                pass
            self._cond.notify_all()

    def _wait_for_holds(self) -> None:
        with self._cond:
            start = None
            while self._holds and min(self._holds) <= self.now() + _EPS and not self.closed:
                if start is None:
                    start = time.monotonic()
                elif time.monotonic() - start > HOLD_WALL_TIMEOUT:
                    log.warning("sim clock: dropping a capture hold at t=%.3f left for %.1f s",
                                min(self._holds), HOLD_WALL_TIMEOUT)
                    self._holds.remove(min(self._holds))
                    continue
                self._cond.wait(timeout=0.05)

    def _advance_to(self, t: float) -> None:
        while self._steps * self.dt < t - _EPS:
            if self.closed:
                # the world is gone: time still moves (the contract of sleep_until), physics does not
                self._steps = max(self._steps, math.ceil(t / self.dt - 1e-6))
                return
            self._wait_for_holds()
            with self.lock:
                if self.closed:
                    continue
                self._step_fn()
                self._steps += 1
            if self.now() >= min(self._waiting, default=math.inf) - _EPS:
                with self._cond:     # wake passive waiters only when one is due, not every step
                    self._cond.notify_all()
            if self.pace_realtime:
                self._pace()

    def _pace(self) -> None:
        wall = time.monotonic()
        if self._wall0 is None:
            self._wall0, self._sim0 = wall, self.now()
            return
        ahead = (self.now() - self._sim0) - (wall - self._wall0)
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -0.25:
            # far behind the wall clock (e.g. a slow render): re-anchor instead of racing
            self._wall0, self._sim0 = wall, self.now()

    def close(self) -> None:
        self.closed = True
        with self._cond:
            self._cond.notify_all()
