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
time, whatever the thread scheduling. A hold belongs to the thread that set
it: one whose thread has died is dropped at once, so a dead reader cannot wedge
the loop, while a live one — a reader still working on a frame, however long a
loaded machine makes that — is waited for, up to :data:`HOLD_WALL_TIMEOUT`
seconds of wall time (a safety net against a wedged reader, logged). A 5 s
timeout for every hold let a busy reader's holds lapse under load: sim time ran
on unseen and approaches lost their targets.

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

#: a live thread's hold is dropped after this many seconds of wall time (a dead thread's at once)
HOLD_WALL_TIMEOUT = 120.0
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
        self._holds: list[tuple[float, threading.Thread]] = []     # (sim time, the thread that set it)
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
        """Stop stepping once sim time reaches ``t`` until :meth:`release_hold` (frame capture);
        the hold is the calling thread's (see the module doc)."""
        with self._cond:
            self._holds.append((t, threading.current_thread()))

    def release_hold(self, t: float) -> None:
        with self._cond:
            for i, (held, _) in enumerate(self._holds):
                if held == t:
                    del self._holds[i]
                    break
            self._cond.notify_all()

    def holds(self) -> list[float]:
        """The sim times held now, earliest first (diagnostics and tests)."""
        with self._cond:
            return sorted(t for t, _ in self._holds)

    def _wait_for_holds(self) -> None:
        with self._cond:
            start = None
            while self._holds and not self.closed:
                due = min(self._holds, key=lambda h: h[0])
                if due[0] > self.now() + _EPS:
                    return
                if not due[1].is_alive():
                    log.warning("sim clock: dropping a capture hold at t=%.3f: its thread %s has ended",
                                due[0], due[1].name)
                    self._holds.remove(due)
                    continue
                if start is None:
                    start = time.monotonic()
                elif time.monotonic() - start > HOLD_WALL_TIMEOUT:
                    log.warning("sim clock: dropping a capture hold at t=%.3f held by %s for %.0f s",
                                due[0], due[1].name, HOLD_WALL_TIMEOUT)
                    self._holds.remove(due)
                    start = None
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
