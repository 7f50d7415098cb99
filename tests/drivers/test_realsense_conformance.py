"""The shared driver conformance suite, on the realsense driver over the software-device emulator.

Only the camera checks apply (the driver provides nothing else; the suite skips
the other kinds). The emulated camera streams in real time, so the rig runs on
the host's monotonic clock, as a real camera would need; 320x240 at 30 fps
keeps it quick. Nothing is loosened: the suite's camera checks hold as written.
"""

from __future__ import annotations

from fetchd.clock import MonotonicClock
from fetchd.drivers.realsense.provider import RealSenseProvider
from fetchd.hil.realsense_emulator import RealSenseEmulator
from fetchd.hil.realsense_source import SyntheticSource
from fetchd.testing.conformance import DriverConformance


def emulated_realsense_rig():
    clock = MonotonicClock()
    emulator = RealSenseEmulator(SyntheticSource(clock, 320, 240, 30))
    config = {"realsense": {"serial": emulator.serial, "width": 320, "height": 240, "fps": 30}}
    return RealSenseProvider(config, context_factory=emulator.context, on_close=emulator.close), clock


class TestRealSenseConformance(DriverConformance):
    factory = staticmethod(emulated_realsense_rig)
