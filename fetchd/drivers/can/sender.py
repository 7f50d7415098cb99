"""The resend thread: keeps the setpoint alive on the wire and ends it at its deadline.

Two watchdogs meet here. The ODrive's own (``axis.config.watchdog_timeout``)
idles an axis that hears no setpoint for that long — the wheels stop if fetchd
dies — so while fetchd lives the current setpoint is repeated every
``period`` (a fraction of that timeout). fetchd's deadline rule says a
command lapses at its ``deadline`` unless renewed: then this thread sends zero
and keeps sending zero (which also keeps feeding the ODrive's watchdog, so
a lapsed command leaves the axis holding still in closed loop rather than
tripping into an error).

The deadline is on the daemon clock; the resend period is wall time (the
wire's and the ODrive's). The thread wakes at whichever comes first.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

from ...clock import Clock

SendPair = Callable[[float, float], None]


class SetpointSender:
    """Owns the current (left, right) axis setpoint and its deadline, and every send of it.

    All setpoint sends — a new command, ``stop()``, the resends, the zero at
    the deadline — happen under one lock, so a resend of an older setpoint can
    never reach the wire after a newer one (a stale non-zero after a stop).
    The lock is held only for one send, which the port bounds to milliseconds.
    """

    def __init__(self, clock: Clock, period: float, send: SendPair) -> None:
        if not period > 0:
            raise ValueError(f"resend period must be > 0 s, got {period!r}")
        self._clock = clock
        self._period = period
        self._send = send
        self._cond = threading.Condition()
        self._setpoint = (0.0, 0.0)
        self._deadline = -float("inf")
        self._was_active = False
        self._last_send = -float("inf")   # wall time (the wire's), see the module doc
        self._last_send_clock = -float("inf")
        self._running = False
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        with self._cond:
            self._setpoint, self._deadline, self._was_active = (0.0, 0.0), -float("inf"), False
            self._running = True
        self._thread = threading.Thread(target=self._run, name="can-base-tx", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        with self._cond:
            self._running = False
            self._cond.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self._thread = None

    def command(self, left: float, right: float, deadline: float) -> None:
        """Send (left, right) now and keep it until ``deadline`` (daemon clock)."""
        with self._cond:
            self._setpoint, self._deadline = (left, right), deadline
            self._was_active = self._clock.now() < deadline
            self._send_locked(*(self._setpoint if self._was_active else (0.0, 0.0)))
            self._cond.notify_all()     # the thread re-plans its wake-up for the new deadline

    def service(self) -> None:
        """Send whatever is due now (a resend, or the zero at a passed deadline).

        The thread calls it on its own; a lockstep clock (time that moves only
        when stepped) calls it at each step too, so the deadline and the resends
        follow that clock however fast it runs.
        """
        with self._cond:
            if self._running:
                self._service_locked()

    def halt(self) -> None:
        """Zero now and from now on."""
        self.command(0.0, 0.0, -float("inf"))

    def current(self, now: float) -> tuple[float, float]:
        """The setpoint in force at ``now`` (zero once its deadline has passed)."""
        with self._cond:
            return self._setpoint if now < self._deadline else (0.0, 0.0)

    def _send_locked(self, left: float, right: float) -> None:
        self._send(left, right)
        self._last_send = time.monotonic()
        self._last_send_clock = self._clock.now()

    def _service_locked(self) -> None:
        now = self._clock.now()
        active = now < self._deadline
        if self._clock.realtime:
            due = time.monotonic() - self._last_send >= self._period
        else:
            due = now - self._last_send_clock >= self._period
        if active != self._was_active or due:
            self._send_locked(*(self._setpoint if active else (0.0, 0.0)))
            self._was_active = active

    def _run(self) -> None:
        with self._cond:
            while self._running:
                self._service_locked()
                wait = self._period - (time.monotonic() - self._last_send)
                now = self._clock.now()
                if now < self._deadline and self._clock.realtime:
                    wait = min(wait, self._deadline - now)
                self._cond.wait(max(wait, 0.001))
