"""The lifecycle the Dynamixel arm and head share: attach to the bus on open, detach on close.

Why not the fakes' ``Lifecycle``: opening here talks to servos for tens of
milliseconds, and ``stop()`` / ``health()`` must not wait behind that. So the
open flag sits under a lock held only for assignments, opens and closes are
serialised by a second lock, and ``stop()`` never takes either.
"""

from __future__ import annotations

import logging
import threading
from typing import Sequence

from ...clock import Clock
from ...errors import DriverError
from ..types import Health, HealthState
from .bus import DynamixelBus
from .servo import Reading, ServoSpec

log = logging.getLogger(__name__)


class BusDevice:
    """open / close / stop / health for a device made of servos on a shared :class:`DynamixelBus`.

    Mixed into :class:`~.arm.DynamixelArm` and :class:`~.head.DynamixelHead`,
    which set ``label`` and pass their servo specs.
    """

    label = "dynamixel device"

    def __init__(self, clock: Clock, bus: DynamixelBus, specs: Sequence[ServoSpec]) -> None:
        self.clock = clock
        self._bus = bus
        self._specs = tuple(specs)
        self._ids = tuple(s.servo_id for s in specs)
        self._flag = threading.Lock()
        self._opening = threading.Lock()
        self._open = False
        self._owner = f"{self.label}#{id(self):x}"

    def open(self) -> None:
        with self._opening:
            if self._open:
                return
            self._bus.attach(self._owner, self._specs)
            with self._flag:
                self._open = True

    def close(self) -> None:
        with self._opening:
            with self._flag:
                was_open, self._open = self._open, False
            if was_open:
                self._bus.hold(self._ids)
                self._bus.detach(self._owner)

    def stop(self) -> None:
        """Bring every servo to rest where it can stop (no swing back). Any thread, any state; never raises."""
        try:
            self._bus.hold(self._ids)
        except Exception:  # stop() is the last line of defence: it must not throw
            log.exception("%s: stop failed", self.label)

    def health(self) -> Health:
        with self._flag:
            if not self._open:
                return Health(HealthState.FAULT, f"{self.label} is not open")
        found = self._bus.problem(self._ids)
        if found is None:
            return Health.ok()
        code, reason = found
        return Health(HealthState.FAULT, f"{self.label}: {reason}", code)

    def _require_open(self) -> None:
        with self._flag:
            if not self._open:
                raise DriverError(f"{self.label} is not open; call open() first")

    def _readings(self, ids: Sequence[int]) -> list[Reading]:
        self._require_open()
        try:
            return self._bus.readings(ids)
        except KeyError:
            raise DriverError(f"{self.label} is not open; call open() first") from None
