#!/usr/bin/env python3
"""Control-loop timing: period error p50/p99/max and overruns, idle and under CPU load.

Runs fetchd's real control loop (the Robot tick on the fake drivers, on the
host's monotonic clock) at 50 Hz and 200 Hz, idle and with two CPU-bound
threads beside it, and in the same run the peer every hand-rolled loop starts
as: ``while True: tick(); time.sleep(period)`` (relative sleeps). Period error
is |actual start-to-start interval − nominal period|.

    .venv/bin/python bench/loop_timing.py            # 60 s per case, as in the issue
    .venv/bin/python bench/loop_timing.py --seconds 5

Load threads: ``python`` runs pure-Python arithmetic (holds the GIL, the worst
case for a Python loop), ``numpy`` runs large matrix products (releases the
GIL, like perception's onnxruntime and numpy work).
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

import numpy as np

from fetchd import config as config_mod
from fetchd.clock import MonotonicClock
from fetchd.control.robot import Robot
from fetchd.drivers.registry import DriverSet


def python_burner(stop: threading.Event) -> None:
    x = 0
    while not stop.is_set():
        for i in range(10_000):
            x += i * i


def numpy_burner(stop: threading.Event) -> None:
    a = np.random.default_rng(0).random((300, 300))
    while not stop.is_set():
        a = (a @ a) / 300.0


def summarise(periods: list[float], nominal: float) -> dict:
    err = np.abs(np.asarray(periods) - nominal) * 1000.0
    return {"p50": float(np.percentile(err, 50)), "p99": float(np.percentile(err, 99)),
            "max": float(err.max()), "n": len(periods)}


def run_fetchd(rate: float, seconds: float) -> tuple[dict, int]:
    cfg = config_mod.load(overrides={"control": {"rate_hz": rate, "stall_timeout": 1.0},
                                     "drivers": {"default": "fake"}})
    drivers = DriverSet(cfg, MonotonicClock())
    drivers.open()
    robot = Robot(cfg, drivers)
    periods: list[float] = []
    last = [None]

    def record(now: float) -> None:
        if last[0] is not None:
            periods.append(now - last[0])
        last[0] = now
    robot.tick_hooks.append(record)
    robot.start()
    robot.wait_running(2.0)
    threading.Event().wait(seconds)
    overruns = robot.loop.stats.overruns
    robot.shutdown()
    drivers.close()
    return summarise(periods, 1.0 / rate), overruns


def run_naive(rate: float, seconds: float) -> tuple[dict, int]:
    period = 1.0 / rate
    periods: list[float] = []
    stop_at = time.monotonic() + seconds
    last = None
    while True:
        now = time.monotonic()
        if now >= stop_at:
            break
        if last is not None:
            periods.append(now - last)
        last = now
        time.sleep(period)
    # the naive loop has no notion of a deadline; count intervals over 1.5 periods as overruns
    overruns = sum(1 for p in periods if p > 1.5 * period)
    return summarise(periods, period), overruns


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="duration of each case")
    ap.add_argument("--rates", type=float, nargs="+", default=[50.0, 200.0])
    ap.add_argument("--loads", nargs="+", default=["idle", "python", "numpy"],
                    choices=["idle", "python", "numpy"])
    args = ap.parse_args()
    default_ms = config_mod.defaults()["control"]["switch_interval_ms"]
    print(f"python {sys.version.split()[0]}; fetchd's loop sets the GIL switch interval to {default_ms} ms "
          f"(process-wide, so the naive loop runs with it too after the first case) and SCHED_FIFO "
          f"when permitted; {args.seconds:.0f} s per case")
    print(f"{'loop':8s} {'rate':>6s} {'load':7s} {'err p50':>8s} {'err p99':>8s} {'err max':>8s} "
          f"{'overruns':>8s}  (ms)")
    for rate in args.rates:
        for load in args.loads:
            for name, fn in (("fetchd", run_fetchd), ("naive", run_naive)):
                stop = threading.Event()
                burners = []
                if load != "idle":
                    target = python_burner if load == "python" else numpy_burner
                    burners = [threading.Thread(target=target, args=(stop,), daemon=True)
                               for _ in range(2)]
                    for b in burners:
                        b.start()
                try:
                    s, overruns = fn(rate, args.seconds)
                finally:
                    stop.set()
                    for b in burners:
                        b.join()
                print(f"{name:8s} {rate:6.0f} {load:7s} {s['p50']:8.3f} {s['p99']:8.3f} "
                      f"{s['max']:8.3f} {overruns:8d}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
