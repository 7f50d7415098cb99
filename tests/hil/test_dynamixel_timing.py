"""The sync-read timing the HIL bench reports: it measures, and it counts failures honestly."""

from __future__ import annotations

import math

import pytest

from fetchd.clock import MonotonicClock
from fetchd.errors import DriverError
from fetchd.hil.dynamixel_emulator import DynamixelEmulator
from fetchd.hil.dynamixel_plant import KinematicJointPlant
from fetchd.hil.dynamixel_timing import time_sync_reads

IDS = (1, 2, 3, 4, 5)


@pytest.fixture
def emulator():
    with DynamixelEmulator(IDS, KinematicJointPlant(MonotonicClock(), {i: 0.0 for i in IDS})) as emu:
        yield emu


def test_times_successful_sync_reads(emulator):
    t = time_sync_reads(emulator.port, IDS, samples=30, reply_timeout=0.2)
    assert t.samples + t.failures == 30 and t.samples > 0
    assert 0.0 < t.p50 <= t.p99 < 0.2
    assert emulator.stats.sync_reads == 30
    assert set(t.to_dict()) == {"p50_ms", "p99_ms", "samples", "failures"}


def test_an_absent_id_is_a_failure_not_a_fast_sample(emulator):
    emulator.set_faults(absent={3})
    t = time_sync_reads(emulator.port, IDS, samples=3, reply_timeout=0.02)
    assert (t.samples, t.failures) == (0, 3) and math.isnan(t.p50)


def test_refuses_a_locked_port_and_bad_arguments(emulator):
    from fetchd.drivers.dynamixel.port import LockedPort
    holder = LockedPort(emulator.port, 0.1)
    holder.open(1_000_000)
    try:
        with pytest.raises(DriverError, match="in use"):
            time_sync_reads(emulator.port, IDS, samples=1)
    finally:
        holder.close()
    with pytest.raises(ValueError, match="samples >= 1"):
        time_sync_reads(emulator.port, IDS, samples=0)
