"""Keep arm-only phases moving when camera frames stop coming: a clock-paced cycle beside the frames.

Why: the manipulator decides once per camera frame (:mod:`.manipulator`),
which is right while it needs the image — looking, planning, verifying. But
a release, a named pose, a place's descent and open need only the arm's own
readings, and they stalled with the camera: in the simulator, a face
recognition that took more than five wall seconds on a loaded machine let the
lockstep clock drop the frame's capture hold and run on, so a hand-over's
release saw no frame for 60 s of sim time and the mission's DELIVER timed
out with the gripper never commanded open. On the robot a stalled camera
would do the same to a release. So while the job is in one of
:data:`FRAMELESS_PHASES` and no frame-driven cycle has run for
:data:`FRAME_LATE` seconds of the daemon's clock, this ticker runs the cycle
itself, every :data:`TICK_S`. While frames keep coming it never acts, so a
lockstep run stays as repeatable as before.

Its thread waits on the daemon's clock: passively on a lockstep clock
(``wait_until``: it never takes over stepping the world), by sleeping on a
wall clock. A clock that offers neither (a test's ManualClock) gets no
thread; tests call :meth:`ArmTicker.tick` themselves.
"""

from __future__ import annotations

import logging
import threading
from typing import Callable

log = logging.getLogger(__name__)

#: the manipulation phases that use no camera frame (arm and gripper readings only; ``place_look``
#: reads perception's latest sighting, which the perception worker keeps up to date)
FRAMELESS_PHASES = frozenset({"pose", "tuck", "place_look", "place_face_bin", "place_above", "place_lower",
                              "place_open", "place_retreat"})
#: a frame-driven cycle older than this (s, daemon clock) is late: the ticker cycles instead
FRAME_LATE = 0.5
#: how often (s, daemon clock) the ticker looks while a frameless phase runs
TICK_S = 0.1
#: how long (wall s) the idle thread waits for a job before it looks again
IDLE_WAIT = 1.0


class ArmTicker:
    """Runs ``cycle()`` while ``frameless()`` (the job is in a frameless phase) and the last
    cycle, ``last_cycle()`` on the daemon's clock, is :data:`FRAME_LATE` old."""

    def __init__(self, name: str, clock, frameless: Callable[[], bool], last_cycle: Callable[[], float],
                 cycle: Callable[[], None]) -> None:
        self.name = name
        self.clock = clock
        self._frameless = frameless
        self._last_cycle = last_cycle
        self._cycle = cycle
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.ticks = 0                  # cycles this ticker ran (for status and tests)

    def _wait(self, t: float) -> None:
        wait_until = getattr(self.clock, "wait_until", None)
        if self.clock.realtime:
            self.clock.sleep_until(t)
        elif wait_until is not None:
            wait_until(t)

    @property
    def threaded(self) -> bool:
        """Whether this clock can pace a thread (wall clock, or lockstep with ``wait_until``)."""
        return self.clock.realtime or getattr(self.clock, "wait_until", None) is not None

    def start(self) -> None:
        if self._thread is None and self.threaded:
            self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
            self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout)

    def wake(self) -> None:
        """A job started: look again now rather than after :data:`IDLE_WAIT`."""
        self._wake.set()

    def due(self, now: float) -> bool:
        """A frameless phase runs and its last cycle is late at ``now``."""
        return self._frameless() and now - self._last_cycle() >= FRAME_LATE

    def tick(self, now: float) -> bool:
        """One look at ``now``: cycle if due; True when it did."""
        if self._stop.is_set() or not self.due(now):
            return False
        self.ticks += 1
        self._cycle()
        return True

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.clear()
            if not self._frameless():
                self._wake.wait(IDLE_WAIT)
                continue
            self._wait(self.clock.now() + TICK_S)
            try:
                self.tick(self.clock.now())
            except Exception:
                log.exception("%s: frameless cycle failed", self.name)
