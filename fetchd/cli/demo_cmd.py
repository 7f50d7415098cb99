"""``fetchd demo``: the README's main job, end to end against a real daemon process.

It starts ``fetchd run`` as a child (exactly what systemd runs) on a private
socket, waits for READY=1, drives the robot a metre forward and a quarter turn
through the JSON-RPC socket — renewing each short-lived command as any client
must, and closing the loop on the daemon's own odometry rather than on wall
time, so it works whether the daemon paces on the wall clock or runs a
simulator faster than real time — prints the status, and stops the daemon with
SIGTERM as systemd would.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from .commands import command


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--driver", default="fake", help="driver for every device (default: fake)")
    p.add_argument("--config", metavar="PATH", help="config file for the daemon")
    p.add_argument("--distance", type=float, default=1.0, help="metres to drive forward")
    p.add_argument("--speed", type=float, default=0.3, help="forward speed, m/s")


def _say(text: str) -> None:
    print(f"[demo] {text}", flush=True)


def _drive_until(client, linear: float, angular: float, done, timeout: float) -> dict:
    """Renew a short drive command until ``done(status)``; then stop. Returns the last status."""
    deadline = time.monotonic() + timeout
    status = client.call("status")
    while not done(status):
        if time.monotonic() > deadline:
            client.call("stop")
            raise RuntimeError(f"the robot did not get there within {timeout} s; last status: {status}")
        client.call("drive", {"linear": linear, "angular": angular, "duration": 0.25})
        status = client.call("status")
    client.call("stop")
    return status


@command("demo", "start a daemon, drive it through the socket, print its status, stop it", _args)
def demo(args: argparse.Namespace) -> int:
    from ..daemon.client import connect
    from ..daemon.launcher import DaemonProcess, LaunchError
    from .fetchctl import format_status

    _say(f"starting `fetchd run --driver {args.driver}` on a private socket ...")
    daemon = DaemonProcess(["--driver", args.driver], config_path=args.config)
    try:
        try:
            daemon.start()
        except LaunchError as exc:
            print(f"fetchd demo: the daemon did not start: {exc}", file=sys.stderr)
            return 1
        _say(f"daemon ready (READY=1) on {daemon.socket_path}")
        with connect(daemon.socket_path) as client:
            start = client.call("status")["pose"]
            _say(f"driving {args.distance:.2f} m forward at {args.speed:.2f} m/s ...")
            _drive_until(client, args.speed, 0.0,
                         lambda s: math.hypot(s["pose"]["x"] - start["x"],
                                              s["pose"]["y"] - start["y"]) >= args.distance, 60.0)
            theta0 = client.call("status")["pose"]["theta"]
            _say("turning 90 degrees left ...")
            _drive_until(client, 0.0, 0.8,
                         lambda s: _angle(s["pose"]["theta"] - theta0) >= math.pi / 2 - 0.02, 60.0)
            status = client.call("status")
            print(format_status(status))
        code = daemon.terminate()
        stopping = any("STOPPING=1" in m for m in daemon.messages)
        _say(f"daemon stopped with exit code {code}"
             + (" after STOPPING=1" if stopping else " (no STOPPING=1 seen)"))
        return 0 if code == 0 else 1
    finally:
        daemon.close()


def _angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))
