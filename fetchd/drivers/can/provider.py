"""CanProvider: the ``can`` driver, building the base from ``[can]`` and the robot description.

The wheel radius and track come from the robot description (the one source
of the robot's geometry), never from ``[can]``, so odometry and the simulator
cannot disagree about the wheels. The bus comes from a zero-argument opener:
python-can from ``[can]`` by default, or one the hardware-in-the-loop harness
passes in (its own emulated wire, :mod:`fetchd.hil.can_wire`).
"""

from __future__ import annotations

from typing import Any, Mapping

from ... import settings
from ...clock import Clock
from ...description import from_config as description_from_config
from ..interfaces import Device
from ..registry import DriverProvider
from .base import CanBase
from .bus import BusOpener, open_python_can
from .odometry import WheelGeometry
from .protocol import codec


class CanProvider(DriverProvider):
    """Builds :class:`CanBase`, the only device of the ``can`` driver."""

    devices = frozenset({"base"})

    def __init__(self, config: Mapping[str, Any], open_bus: BusOpener | None = None) -> None:
        super().__init__(config)
        self.settings = settings.section(config.get("can", {}) or {}, "can")
        s = self.settings
        self.robot = description_from_config(config)
        self.geometry = WheelGeometry(self.robot.base.wheel_radius, self.robot.base.wheel_separation,
                                      s.left_sign, s.right_sign)
        self.open_bus: BusOpener = open_bus or (
            lambda: open_python_can(s.interface, s.channel, s.bitrate))
        self.created: list[CanBase] = []

    def create(self, kind: str, clock: Clock) -> Device:
        if kind not in self.devices:
            raise ValueError(f"the can driver has no device '{kind}'; it provides: base")
        s = self.settings
        base = CanBase(clock, self.open_bus, codec(s.firmware), self.geometry,
                       (s.left_node, s.right_node), s.watchdog_timeout, s.heartbeat_timeout)
        self.created.append(base)
        return base
