"""Command-to-wire latency of the ``can`` base: ``set_velocity()`` until the ODrive has the frame.

Why a function and not a script: the hardware-in-the-loop benchmark
(``bench/hil.py``) and tests call it on whatever driver and emulator they
built. Each sample commands a velocity no earlier sample used, so the frame
that ends it cannot be a resend of an older setpoint, and waits on the
emulator's receive listener (no polling); the time is taken with the
performance counter on both sides, in one process.
"""

from __future__ import annotations

import math
import threading
import time

from ..drivers.can.protocol import Cmd
from ..drivers.interfaces import Base
from .odrive_emulator import OdriveEmulator, Received


def command_to_wire_latency(base: Base, emulator: OdriveEmulator, node: int, wheel_rev_s,
                            samples: int = 200, timeout: float = 1.0) -> dict:
    """p50/p99/max (s) over ``samples`` commands from ``set_velocity`` to the emulator's receipt.

    ``node`` is the axis whose Set_Input_Vel ends a sample; ``wheel_rev_s(linear, angular)``
    gives the rev/s the driver sends it (e.g. ``lambda v, w: geometry.wheel_rev_s(v, w)[0]``).
    The base must be open; it is stopped afterwards.
    """
    if not (isinstance(samples, int) and samples >= 1):
        raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
    arrived = threading.Event()
    expect = {"vel": math.nan, "t": math.nan}

    def listener(rec: Received) -> None:
        if rec.cmd == Cmd.SET_INPUT_VEL and rec.node == node and \
                math.isclose(rec.signals["Input_Vel"], expect["vel"], rel_tol=1e-5, abs_tol=1e-9):
            expect["t"] = rec.t_perf
            arrived.set()

    emulator.add_listener(listener)
    times = []
    try:
        for i in range(samples):
            linear = 0.05 + 0.0005 * (i % 200) * (1 if i % 2 else -1)
            expect["vel"] = float(wheel_rev_s(linear, 0.0))
            arrived.clear()
            t0 = time.perf_counter()
            base.set_velocity(linear, 0.0, base.clock.now() + 0.5)
            if not arrived.wait(timeout):
                raise TimeoutError(f"Set_Input_Vel {expect['vel']:.6f} rev/s for node {node} did not "
                                   f"reach the emulator within {timeout} s (sample {i})")
            times.append(expect["t"] - t0)
    finally:
        emulator.remove_listener(listener)
        base.stop()
    times.sort()
    return {"samples": len(times), "p50": _quantile(times, 0.50), "p99": _quantile(times, 0.99),
            "max": times[-1]}


def _quantile(sorted_values: list[float], q: float) -> float:
    idx = min(len(sorted_values) - 1, max(0, math.ceil(q * len(sorted_values)) - 1))
    return sorted_values[idx]
