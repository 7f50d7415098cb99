"""How long one GroupSyncRead of the arm takes through the driver's port (the HIL bench calls this).

It times exactly what the driver's I/O thread does each tick -- the driver's
:class:`~fetchd.drivers.dynamixel.port.LockedPort` (select-based waits, the
exclusive lock) and one ``GroupSyncRead`` of the state block -- against
whatever answers on ``port``: the emulator in the harness, the real servos on
the robot. The bus must not be open elsewhere (the port lock would refuse).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class SyncReadTiming:
    """Seconds per successful sync read, and how many of the attempts failed."""

    p50: float
    p99: float
    samples: int
    failures: int

    def to_dict(self) -> dict:
        return {"p50_ms": self.p50 * 1e3, "p99_ms": self.p99 * 1e3, "samples": self.samples,
                "failures": self.failures}


def time_sync_reads(port: str, ids: Sequence[int], samples: int = 200, baudrate: int = 1_000_000,
                    reply_timeout: float = 0.034) -> SyncReadTiming:
    """Time ``samples`` GroupSyncReads of ``ids``' state block on ``port`` (p50 / p99 of the successes)."""
    from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, PacketHandler

    from ..drivers.dynamixel import control_table as ct
    from ..drivers.dynamixel.port import LockedPort

    if samples < 1 or not ids:
        raise ValueError(f"need samples >= 1 and at least one id, got samples={samples}, ids={list(ids)}")
    handler = LockedPort(port, reply_timeout)
    handler.open(baudrate)
    try:
        ph = PacketHandler(2.0)
        reader = GroupSyncRead(handler, ph, *ct.STATE_BLOCK)
        for sid in ids:
            reader.addParam(int(sid))
        times, failures = [], 0
        for _ in range(samples):
            t0 = time.perf_counter()
            result = reader.txRxPacket()
            dt = time.perf_counter() - t0
            if result == COMM_SUCCESS and all(reader.isAvailable(int(i), *ct.STATE_BLOCK) for i in ids):
                times.append(dt)
            else:
                failures += 1
    finally:
        handler.close()
    if not times:
        return SyncReadTiming(float("nan"), float("nan"), 0, failures)
    p50, p99 = np.percentile(times, [50, 99])
    return SyncReadTiming(float(p50), float(p99), len(times), failures)
