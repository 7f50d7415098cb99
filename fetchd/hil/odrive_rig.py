"""A ``can`` base driver wired to an ODrive emulator: what tests, the conformance suite and the bench build.

Why here: the driver, the emulator, the wire and the plant must be put
together the same way wherever they meet — one in-process ``virtual``
channel of its own, the driver's ``[can]`` node ids on the emulator, the
ODrive watchdog configured to the driver's ``watchdog_timeout`` — and the
emulator must end when the provider is closed.
"""

from __future__ import annotations

import itertools
import os
from typing import Any, Mapping

from .. import config as config_mod
from ..clock import Clock
from ..drivers.can.provider import CanProvider
from .can_wire import open_bus
from .odrive_axis import AxisConfig
from .odrive_emulator import OdriveEmulator
from .odrive_lockstep import WireLockstepClock
from .odrive_plant import KinematicWheelPlant, WheelPlant

_CHANNELS = itertools.count()


class EmulatedCanProvider(CanProvider):
    """A :class:`CanProvider` whose bus is a virtual wire to :attr:`emulator`; closing it ends both."""

    def __init__(self, config: Mapping[str, Any], emulator: OdriveEmulator, channel: str) -> None:
        super().__init__(config, open_bus=lambda: open_bus("virtual", channel))
        self.emulator = emulator
        self.channel = channel

    def close(self) -> None:
        self.emulator.close()


def emulated_can_base(clock: Clock, config: Mapping[str, Any] | None = None,
                      plant: WheelPlant | None = None, start: bool = True,
                      **emulator_kwargs: Any) -> EmulatedCanProvider:
    """A provider for the ``can`` driver over a fresh virtual channel to a running emulator.

    ``config`` is a (partial) daemon config; its ``[can]`` node ids and watchdog timeout
    configure the emulator. ``plant`` defaults to an instantaneous kinematic one on ``clock``.
    """
    cfg = config_mod.merge(config_mod.defaults(), dict(config or {}), "emulated can base")
    can_cfg = cfg["can"]
    nodes = (can_cfg["left_node"], can_cfg["right_node"])
    channel = f"fetchd-odrive-{os.getpid()}-{next(_CHANNELS)}"
    emulator = OdriveEmulator(open_bus("virtual", channel), nodes,
                              plant or KinematicWheelPlant(clock, nodes), clock,
                              config=AxisConfig(watchdog_timeout=can_cfg["watchdog_timeout"]),
                              **emulator_kwargs)
    if start:
        emulator.start()
    return EmulatedCanProvider(cfg, emulator, channel)


def lockstep_can_base(config: Mapping[str, Any] | None = None, start: float = 100.0,
                      step: float = 0.005) -> tuple[EmulatedCanProvider, WireLockstepClock]:
    """A provider and the lockstep clock that steps its emulator (see :mod:`.odrive_lockstep`)."""
    clock = WireLockstepClock(start, step)
    provider = emulated_can_base(clock, config, start=False)
    clock.attach(provider.emulator, lambda: list(provider.created))
    return provider, clock
