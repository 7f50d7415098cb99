"""The wires in lockstep with physics: each physics step serves the CAN wire, and the serial bus keeps up.

Why: on the simulator's lockstep clock, time moves only when the control
loop sleeps, and as fast as the CPU allows. Left to themselves the driver's
and the emulators' threads run on the wall clock, so a fast simulation would
outrun the CAN resends and trip the ODrive's watchdog, and a slow one would
see stale encoders. So, as :mod:`.odrive_lockstep` does for a manual clock,
a pre-step hook makes every physics step also a wire step:

1. **CAN.** The ODrive emulator's clock (a
   :class:`~.odrive_lockstep.WireLockstepClock` that never runs ahead) is
   moved to the step's time: every open ``can`` base does what is due
   (``CanBase.service``: a resend, the zero at a deadline), the emulator takes
   the host's frames, runs its axes and watchdog and sends its cyclic
   messages, and the step waits (wall time, bounded) until the driver's
   receive thread has handled each of them.
2. **Serial.** At the Dynamixel bus's own rate *in sim time*, the step wakes
   the bus's I/O thread and waits for one complete tick (goal sync write,
   state sync read), bounded by :data:`SERIAL_SETTLE` of wall time so a
   faulty wire (latency, an absent servo's timeouts) slows the world down
   instead of wedging it.

The emulators answer from this process, so they share its GIL, which a real
servo does not: a pybullet render holds the GIL for tens of milliseconds and
would make a servo miss its reply timeout. So every serial tick is kept
apart from the world (:meth:`SimWireSync.tick_guard`, the bus's
``tick_guard``): a tick the step asked for runs while the step holds the
world still, and any other (a ``stop()`` wakes the bus at once) waits for
the next step to ask -- in lockstep nothing moves before then anyway -- and
runs on its own only when no step comes for :data:`DEFER_TICK` (the world is
not moving: opening, closing). (Taking the pybullet lock for such a tick
instead would stall the world for as long as a faulty wire makes the tick.)

The RealSense path needs no step: its frames are rendered when sim time
reaches them (:mod:`.sim_source`). The hooks run on whichever thread steps
the world, inside the step, under the pybullet lock -- which is why the
plants never call pybullet from the emulators' side (:mod:`.sim_plants`).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from typing import Callable, Iterable, Iterator

from ..drivers.can.base import CanBase
from .odrive_lockstep import WireLockstepClock

log = logging.getLogger(__name__)

#: wall seconds a physics step waits, at most, for the serial bus to complete a tick
SERIAL_SETTLE = 1.0
#: wall seconds a tick nobody stepping asked for waits for a step to ask, before it runs on its own
DEFER_TICK = 2.0
#: how often, wall s, a deferred tick looks whether its bus is shutting down (see tick_guard)
SHUTDOWN_POLL = 0.02


class SimWireSync:
    """A pre-step hook stepping the CAN wire every physics step and the serial bus at its rate."""

    def __init__(self, wire_clock: WireLockstepClock, serial_rate_hz: float) -> None:
        if not serial_rate_hz > 0:
            raise ValueError(f"serial_rate_hz must be > 0, got {serial_rate_hz!r}")
        self.wire_clock = wire_clock
        self.serial_period = 1.0 / float(serial_rate_hz)
        self._serial_bus = None
        self._world_lock = None
        self._requested = threading.Event()
        self._next_serial = -float("inf")
        #: serial ticks that did not complete within SERIAL_SETTLE (a faulty wire)
        self.serial_unsettled = 0
        self.serial_syncs = 0

    def attach_can(self, emulator, bases: Callable[[], Iterable[CanBase]]) -> None:
        self.wire_clock.attach(emulator, bases)

    def attach_serial(self, bus, world_lock) -> None:
        """The Dynamixel bus (``DynamixelBus``) to keep up with sim time; ``world_lock`` the pybullet lock."""
        self._serial_bus = bus
        self._world_lock = world_lock

    @contextlib.contextmanager
    def tick_guard(self) -> Iterator[None]:
        """Around each serial tick (on the bus's thread): wait for a step to ask for it (see the module doc)."""
        if self._world_lock is not None and self._await_request():
            # one request, one tick: a bus thread woken again (a stop()) before the step has
            # withdrawn its request must wait for the next, not tick again beside the world
            self._requested.clear()
        yield

    def _await_request(self) -> bool:
        """Wait (up to DEFER_TICK) for a step to ask for a tick; give up at once when the bus shuts
        down -- closing a device wakes the bus, and nobody steps while the harness closes."""
        bus = self._serial_bus
        give_up = time.monotonic() + DEFER_TICK
        while bus is None or bus.running:
            left = give_up - time.monotonic()
            if left <= 0:
                return False
            if self._requested.wait(min(left, SHUTDOWN_POLL)):
                return True
        return False

    def pre_step(self, now: float) -> None:
        if now > self.wire_clock.now():
            self.wire_clock.sleep_until(now)
        bus = self._serial_bus
        if bus is not None and bus.is_open and now >= self._next_serial:
            self._next_serial = now + self.serial_period
            self._requested.set()
            try:
                bus.wake()
                self.serial_syncs += 1
                if not bus.wait_ticks(1, timeout=SERIAL_SETTLE):
                    self.serial_unsettled += 1
            finally:
                self._requested.clear()
