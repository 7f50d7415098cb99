"""What every simulated device shares: the simulation handle and the open/closed state.

``stop()`` must be callable from any thread at any time (the stall watchdog
calls it), so devices only *record* commands under a small per-device lock;
the simulation's pre-step hooks turn them into motor commands inside the
physics step, under the pybullet lock. Nothing but the clock ever steps.
"""

from __future__ import annotations

import math
import threading

from ..drivers.types import Health, HealthState
from ..errors import CommandRejected, DriverError
from .engine import Simulation


class SimDevice:
    """Mixin holding the simulation and the lifecycle flags of one device."""

    def _init_sim(self, sim: Simulation) -> None:
        self.sim = sim
        self._state_lock = threading.Lock()
        self._opened = False
        self._closed = False
        self._hooked = False

    def _open_common(self) -> None:
        if self.sim.closed:
            raise DriverError(f"sim {self.kind}: the simulation is closed")
        if self._closed:
            raise DriverError(f"sim {self.kind}: cannot reopen a closed device")
        self._opened = True

    def _require_open(self) -> None:
        if not self._opened or self._closed:
            raise DriverError(f"sim {self.kind}: device is not open")
        if self.sim.closed:
            raise DriverError(f"sim {self.kind}: the simulation is closed")

    def _close_common(self) -> None:
        try:
            self.stop()
        finally:
            self._closed = True
            self._opened = False

    def health(self) -> Health:
        if self.sim.closed:
            return Health(HealthState.FAULT, "simulation closed")
        if self._closed:
            return Health(HealthState.FAULT, "closed")
        if not self._opened:
            return Health(HealthState.FAULT, "not open")
        return Health.ok()


def require_finite(kind: str, **values: float) -> None:
    """Reject non-finite command values before anything can move."""
    for name, v in values.items():
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise CommandRejected(f"sim {kind}: {name} = {v!r} is not a finite number; nothing moved")
