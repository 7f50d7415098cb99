"""The driver conformance suite on the dynamixel arm and head, over the emulated bus.

Real time throughout (the servos' far end is an emulator thread on a pty), so
this is the slowest driver suite; the tolerances are the suite's defaults
except where the wire really differs, each said below.
"""

from __future__ import annotations

import pytest

from fetchd.testing.conformance import DriverConformance

from .dynamixel_rig import emulated

pytestmark = pytest.mark.slow


class TestDynamixelConformance(DriverConformance):
    factory = staticmethod(emulated)
    # The one tolerance loosened: the rig runs on the host's monotonic clock (the emulator is a real
    # pty's far end), so any time the scheduler keeps this process off the CPU counts against the
    # settle bound, which it never does on a lockstep clock. Measured on a loaded 2-core CI box:
    # stalls of up to ~1 s. Position, joint and aperture tolerances stay the suite's defaults.
    settle_slack = 2.0
