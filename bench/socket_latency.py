#!/usr/bin/env python3
"""Socket benchmark: ``status`` round-trip latency p50/p99/max and requests/s
with 1 and 8 concurrent clients, against a live server.

The server side is the real daemon stack (fetchd.daemon.app.Daemon with the
fake drivers, so the control loop runs beside the server) when it is
importable, otherwise RpcServer over a robot double; the script says which.
Clients run in separate processes so that they do not compete with the server
for the GIL — on the robot, fetchctl and the voice front-end are other
processes too. The loop statistics reported by ``status`` after each phase are
printed alongside, since socket load must not disturb the loop.

    .venv/bin/python bench/socket_latency.py [--duration 3] [--clients 1 8] [--double]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import shutil
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fetchd import config as fconfig  # noqa: E402
from fetchd.daemon.client import RpcClient  # noqa: E402
from fetchd.events import EventBus  # noqa: E402

WARMUP_CALLS = 50


class BenchRobot:
    """Minimal robot double (used only if the real stack cannot be imported)."""

    command_timeout = 0.5

    def __init__(self) -> None:
        self.events = EventBus()
        self._lock = threading.Lock()
        self.commands = 0

    def status(self) -> dict:
        with self._lock:
            return {"state": "idle",
                    "health": {k: {"state": "ok", "reason": ""}
                               for k in ("camera", "base", "head", "arm")},
                    "pose": {"x": 0.0, "y": 0.0, "theta": 0.0},
                    "loop": {"rate_hz": 0.0, "p50_ms": 0.0, "p99_ms": 0.0, "max_ms": 0.0,
                             "overruns": 0, "ticks": 0},
                    "estop": {"latched": False, "reason": None}}

    def drive(self, linear: float, angular: float, duration: float | None) -> dict:
        return {"linear": linear, "angular": angular, "duration": duration or 0.5}

    def stop(self) -> None:
        with self._lock:
            self.commands += 1

    def estop(self, reason: str) -> None:
        with self._lock:
            self.commands += 1

    def reset_estop(self) -> None:
        with self._lock:
            self.commands += 1


def start_backend(sock: str, force_double: bool) -> tuple[str, Any]:
    """Returns (description, object with .stop()/.shutdown())."""
    cfg = fconfig.load(overrides={"daemon": {"socket": sock}})
    if not force_double:
        try:
            from fetchd.daemon.app import Daemon
            from fetchd.daemon.systemd import Notifier
        except ImportError as exc:
            print(f"real daemon not importable ({exc}); using the robot double")
        else:
            daemon = Daemon(cfg, notifier=Notifier(None))
            daemon.start()
            return (f"real Daemon + Robot, drivers {daemon.drivers.choice}, loop "
                    f"{cfg['control']['rate_hz']:.0f} Hz", daemon)
    from fetchd.daemon.methods import robot_methods
    from fetchd.daemon.server import RpcServer
    robot = BenchRobot()
    server = RpcServer(cfg, robot_methods(robot), robot.events).start()
    return "robot double (no control loop)", server


def stop_backend(backend: Any) -> None:
    (getattr(backend, "shutdown", None) or backend.stop)()


def client_worker(path: str, duration: float, go: Any, results: Any) -> None:
    """One client process: warm up, report ready, then time status calls until done."""
    with RpcClient.connect(path, timeout=10) as c:
        for _ in range(WARMUP_CALLS):
            c.call("status")
        results.put("ready")
        go.wait()
        lat: list[float] = []
        end = time.perf_counter() + duration
        while True:
            t0 = time.perf_counter()
            c.call("status")
            t1 = time.perf_counter()
            lat.append(t1 - t0)
            if t1 >= end:
                break
        results.put(lat)


def percentile(sorted_values: list[float], q: float) -> float:
    idx = min(len(sorted_values) - 1, max(0, round(q * (len(sorted_values) - 1))))
    return sorted_values[idx]


def run_phase(path: str, n: int, duration: float) -> dict[str, float]:
    ctx = mp.get_context("spawn")
    go, results = ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=client_worker, args=(path, duration, go, results))
             for _ in range(n)]
    for p in procs:
        p.start()
    for _ in range(n):
        if results.get(timeout=60) != "ready":
            raise RuntimeError("client worker failed to start")
    t0 = time.perf_counter()
    go.set()
    lat: list[float] = []
    for _ in range(n):
        lat.extend(results.get(timeout=duration + 60))
    wall = time.perf_counter() - t0
    for p in procs:
        p.join(10)
    lat.sort()
    return {"clients": n, "requests": len(lat), "rps": len(lat) / wall,
            "p50_ms": percentile(lat, 0.50) * 1e3, "p99_ms": percentile(lat, 0.99) * 1e3,
            "max_ms": lat[-1] * 1e3, "mean_ms": statistics.fmean(lat) * 1e3}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=3.0, help="seconds per phase")
    ap.add_argument("--clients", type=int, nargs="+", default=[1, 8])
    ap.add_argument("--double", action="store_true", help="use the robot double even if the "
                                                          "real stack is importable")
    args = ap.parse_args(argv)
    tmp = tempfile.mkdtemp(prefix="fdb", dir="/tmp")
    path = f"{tmp}/bench.sock"
    desc, backend = start_backend(path, args.double)
    try:
        print(f"backend: {desc}")
        print(f"socket:  {path}; {args.duration:.1f} s per phase; clients in separate processes")
        print(f"{'clients':>7} {'requests':>9} {'req/s':>9} {'p50 ms':>8} {'p99 ms':>8} "
              f"{'max ms':>8}   loop (from status) p50/p99/max ms, overruns")
        for n in args.clients:
            r = run_phase(path, n, args.duration)
            with RpcClient.connect(path) as c:
                loop = c.call("status").get("loop", {})
            print(f"{r['clients']:>7} {r['requests']:>9} {r['rps']:>9.0f} {r['p50_ms']:>8.3f} "
                  f"{r['p99_ms']:>8.3f} {r['max_ms']:>8.3f}   "
                  f"{loop.get('p50_ms', 0):.2f}/{loop.get('p99_ms', 0):.2f}/"
                  f"{loop.get('max_ms', 0):.2f}, {loop.get('overruns', '?')}")
    finally:
        stop_backend(backend)
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
