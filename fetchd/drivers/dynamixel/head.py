"""DynamixelHead: pan and tilt, one X-series servo each, limits from the robot description.

Targets are checked against the description's limits before they reach the
bus; at the deadline the bus's I/O thread holds both servos where they have
got to, as the interface requires.
"""

from __future__ import annotations

from typing import Mapping

from ...clock import Clock
from ...errors import DriverError
from ..fake.common import check_finite, check_joint
from ..interfaces import Head
from ..types import HeadState, JointLimit
from .bus import DynamixelBus
from .device import BusDevice
from .servo import ServoSpec


class DynamixelHead(BusDevice, Head):
    """Pan/tilt on the shared bus."""

    label = "dynamixel head"

    def __init__(self, clock: Clock, bus: DynamixelBus, pan: ServoSpec, tilt: ServoSpec,
                 limits: Mapping[str, JointLimit]) -> None:
        self._pan_id, self._tilt_id = pan.servo_id, tilt.servo_id
        self._limits = {"pan": limits["pan"], "tilt": limits["tilt"]}
        BusDevice.__init__(self, clock, bus, [pan, tilt])
        Head.__init__(self, clock)

    @property
    def limits(self) -> Mapping[str, JointLimit]:
        return dict(self._limits)

    def set_target(self, pan: float, tilt: float, deadline: float) -> None:
        p = check_joint(self.label, "pan", pan, self._limits["pan"])
        t = check_joint(self.label, "tilt", tilt, self._limits["tilt"])
        d = check_finite(self.label, "deadline", deadline)
        self._require_open()
        try:
            self._bus.command({self._pan_id: p, self._tilt_id: t}, d)
        except KeyError:
            raise DriverError(f"{self.label} is not open; call open() first") from None

    def state(self) -> HeadState:
        pan, tilt = self._readings((self._pan_id, self._tilt_id))
        return HeadState(pan.position, tilt.position, min(pan.stamp, tilt.stamp))
