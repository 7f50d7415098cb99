"""Where an emulated ODrive's wheels get their motion: the *plant* behind the CAN wire.

Why a protocol: the ODrive emulator speaks the wire, the plant moves the
wheels. The tests use :class:`KinematicWheelPlant` (exact, on an injected
clock); the hardware-in-the-loop provider implements :class:`WheelPlant` on
the pybullet base, so the same emulator drives simulated physics and the
encoder estimates the driver reads are the sim's wheel angles.

Units are the ODrive's: turns of the motor shaft (rev) and rev/s, in the
axis' own sense (the driver applies each wheel's sign).
"""

from __future__ import annotations

import math
import threading
from abc import ABC, abstractmethod

from ..clock import Clock


class WheelPlant(ABC):
    """The wheels behind a set of ODrive axes, keyed by node id."""

    @abstractmethod
    def command(self, node_id: int, vel_rev_s: float) -> None:
        """The axis' velocity setpoint is now ``vel_rev_s`` (0 when the axis is idle)."""

    @abstractmethod
    def measure(self, node_id: int) -> tuple[float, float]:
        """The axis' ``(position rev, velocity rev/s)`` now."""


class KinematicWheelPlant(WheelPlant):
    """Wheels that follow their setpoint instantly (``time_constant`` 0) or as a first-order lag.

    Positions are integrated exactly between calls on ``clock`` (a ManualClock in
    unit tests, the monotonic clock when the emulator runs in real time), so
    however often the emulator samples, the position is the integral of the
    velocity it reports.
    """

    def __init__(self, clock: Clock, node_ids, time_constant: float = 0.0) -> None:
        if not (math.isfinite(time_constant) and time_constant >= 0):
            raise ValueError(f"time_constant must be a finite number >= 0 s, got {time_constant!r}")
        self.clock = clock
        self.time_constant = float(time_constant)
        self._lock = threading.Lock()
        now = clock.now()
        # per node: [position, velocity, setpoint, stamp]
        self._wheels = {int(n): [0.0, 0.0, 0.0, now] for n in node_ids}

    def _wheel(self, node_id: int) -> list[float]:
        try:
            return self._wheels[node_id]
        except KeyError:
            raise KeyError(f"the plant has no wheel for node {node_id}; nodes: "
                           f"{', '.join(map(str, sorted(self._wheels)))}") from None

    def _advance(self, w: list[float], now: float) -> None:
        dt = now - w[3]
        if dt <= 0:
            return
        pos, vel, sp = w[0], w[1], w[2]
        if self.time_constant == 0.0:
            w[0] = pos + sp * dt
            w[1] = sp
        else:
            decay = math.exp(-dt / self.time_constant)
            # v(t) = sp + (v0 - sp) e^{-t/tau};  x(t) = x0 + sp t + (v0 - sp) tau (1 - e^{-t/tau})
            w[0] = pos + sp * dt + (vel - sp) * self.time_constant * (1.0 - decay)
            w[1] = sp + (vel - sp) * decay
        w[3] = now

    def command(self, node_id: int, vel_rev_s: float) -> None:
        with self._lock:
            w = self._wheel(node_id)
            self._advance(w, self.clock.now())
            w[2] = float(vel_rev_s)
            if self.time_constant == 0.0:
                w[1] = w[2]              # an instant wheel has its new speed already

    def measure(self, node_id: int) -> tuple[float, float]:
        with self._lock:
            w = self._wheel(node_id)
            self._advance(w, self.clock.now())
            return w[0], w[1]
