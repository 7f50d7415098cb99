"""The shared driver conformance suite on the ``can`` base, over the ODrive emulator on a virtual wire.

Run twice. In lockstep (:mod:`fetchd.hil.odrive_lockstep`): time moves only
when the suite sleeps, and each step lets the driver handle every frame of
that step, so the verdict does not depend on how busy the machine is. In
real time (``slow``): the emulator on its own thread, the monotonic clock,
as on the robot; a loaded machine can stall the process past the ODrive's
watchdog there, which is why it is not the one CI relies on.

The wheels are kinematic (instant), so the suite's default tolerances hold;
the wire adds only its 10 ms encoder cycle and sub-millisecond latency.
"""

from __future__ import annotations

import pytest

from fetchd.clock import MonotonicClock
from fetchd.hil.odrive_rig import emulated_can_base, lockstep_can_base
from fetchd.testing.conformance import DriverConformance


def lockstep_rig():
    return lockstep_can_base()


def realtime_rig():
    clock = MonotonicClock()
    return emulated_can_base(clock), clock


class TestCanConformance(DriverConformance):
    factory = staticmethod(lockstep_rig)


@pytest.mark.slow
class TestCanConformanceRealtime(DriverConformance):
    factory = staticmethod(realtime_rig)
