"""A lockstep clock for the CAN wire: sleeping means stepping the emulator, then letting the driver catch up.

Why: in real time the driver's and the emulator's threads, and the wheels,
move with the wall clock, so a busy machine (a stalled process, another
job's load) moves the wheels while nobody commands them and trips the
ODrive's watchdog — the test measures the machine, not the driver. On this
clock time moves only in :meth:`WireLockstepClock.sleep_until`, in steps of
``step`` seconds; each step

1. lets every open ``can`` base do what is due on the wire at the new time
   (``CanBase.service``: a resend, the zero at a deadline),
2. polls the emulator (not started on a thread): it takes the host's frames,
   runs its axes and watchdog, and sends its due cyclic messages,
3. waits (wall time, bounded by ``settle_timeout``) until each base's receive
   thread has handled every frame the emulator sent it.

So every frame is handled at the step it belongs to, whatever the thread
scheduling, and the wheels move exactly the commanded time. The driver code
is the robot's; only its clock is the test's (as on the simulator's
lockstep clock).
"""

from __future__ import annotations

import threading
import time
from typing import Callable, Iterable

from ..clock import ManualClock
from ..drivers.can.base import CanBase
from .odrive_emulator import OdriveEmulator


class WireLockstepClock(ManualClock):
    """A manual clock whose ``sleep_until`` steps an :class:`OdriveEmulator` and the bases on its wire."""

    realtime = False

    def __init__(self, start: float = 0.0, step: float = 0.005, settle_timeout: float = 0.5) -> None:
        if not step > 0:
            raise ValueError(f"step must be > 0 s, got {step!r}")
        super().__init__(start)
        self.step = float(step)
        self.settle_timeout = float(settle_timeout)
        self._emulator: OdriveEmulator | None = None
        self._bases: Callable[[], Iterable[CanBase]] = lambda: ()
        self._stepping = threading.RLock()
        self._baseline: dict[int, tuple[object, int]] = {}   # id(receiver) -> (receiver, emulator.sent)
        self.unsettled_steps = 0

    def attach(self, emulator: OdriveEmulator, bases: Callable[[], Iterable[CanBase]]) -> None:
        """Step ``emulator`` and the bases ``bases()`` returns (those open are served)."""
        self._emulator = emulator
        self._bases = bases

    def sleep_until(self, t: float) -> None:
        with self._stepping:
            while True:
                now = self.now()
                if now >= t:
                    return
                self.set(min(t, now + self.step))
                self._step_wire()

    def _step_wire(self) -> None:
        emulator = self._emulator
        if emulator is None:
            return
        progress = []
        for base in self._bases():
            p = base.rx_progress()
            if p is None:
                continue
            receiver, _ = p
            # a receiver first seen now has missed nothing: the emulator sends only while stepped
            self._baseline.setdefault(id(receiver), (receiver, emulator.sent))
            progress.append(base)
            base.service()
        emulator.poll()
        self._settle(emulator, progress)

    def _settle(self, emulator: OdriveEmulator, bases: list[CanBase]) -> None:
        end = time.monotonic() + self.settle_timeout
        wake = threading.Event()
        for base in bases:
            while True:
                p = base.rx_progress()
                if p is None:
                    break
                receiver, taken = p
                _, sent_before = self._baseline.get(id(receiver), (receiver, emulator.sent))
                if taken >= emulator.sent - sent_before:
                    break
                if time.monotonic() > end:
                    self.unsettled_steps += 1      # a frame lost (bus-off): go on, do not wedge
                    return
                wake.wait(0.0002)
