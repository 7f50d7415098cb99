"""``fetchd hil run SCENARIO`` and ``fetchd hil list``: the hardware-in-the-loop scenarios from the command line.

``run`` starts a ``fetchd run`` child on the ``hil`` driver (as ``fetchd
demo`` does: a private socket, READY=1 awaited) -- or talks to a daemon
already running, with ``--socket`` -- runs one scenario of
:mod:`fetchd.hil.scenarios` and prints its pass/fail report (``--json`` for
machines). The exit status is 0 only when every check passed.

A daemon it starts gets the effective config (``--config`` and ``--set``)
with every device on ``hil`` and the health poll at the loop's rate, so a
fault's reaction is measured against "3 control ticks + the device's
timeout", not against the health poll's period.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from .commands import command


def _args(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    r = sub.add_parser("run", help="run one scenario and print its report")
    r.add_argument("scenario", help="a motion scenario (square, head-sweep, arm-reach, search) or a "
                                    "fault scenario (see `fetchd hil list`)")
    r.add_argument("--fault", metavar="NAME", help="inject this wire fault during a motion scenario")
    r.add_argument("--json", action="store_true", help="print the report as JSON")
    r.add_argument("--socket", metavar="PATH", help="use the hil daemon on this socket instead of starting one")
    r.add_argument("--config", metavar="PATH", help="config file for the daemon (and the budgets)")
    r.add_argument("--set", metavar="SECTION.KEY=VALUE", action="append", default=[],
                   help="config override, the value in TOML syntax (repeatable), e.g. sim.camera_width=320")
    sub.add_parser("list", help="list the scenarios and the wire faults")


def _say(text: str) -> None:
    print(f"[hil] {text}", file=sys.stderr, flush=True)


@command("hil", "hardware-in-the-loop scenarios against the real drivers over emulated wires", _args)
def hil(args: argparse.Namespace) -> int:
    from ..hil import scenarios
    from ..hil.faults import FAULTS
    if args.action == "list":
        print("motion scenarios: " + ", ".join(scenarios.MOTION))
        for f in FAULTS.values():
            print(f"{f.name:20s} {f.wire:10s} {f.reaction:13s} {f.summary}")
        return 0
    return _run(args)


def _config(args: argparse.Namespace) -> dict:
    from .. import config as config_mod
    from ..config import parse_override
    over: dict = {"drivers": {"default": "hil", "camera": "", "base": "", "head": "", "arm": ""}}
    for text in args.set:
        for section, table in parse_override(text).items():
            over.setdefault(section, {}).update(table)
    cfg = config_mod.load(args.config, over)
    if not any(t.startswith("control.health_rate_hz=") for t in args.set):
        cfg = config_mod.merge(cfg, {"control": {"health_rate_hz": cfg["control"]["rate_hz"]}}, "fetchd hil")
    return cfg


def _run(args: argparse.Namespace) -> int:
    from .. import config as config_mod
    from ..daemon.client import connect
    from ..daemon.launcher import DaemonProcess, LaunchError
    from ..errors import FetchdError
    from ..hil import scenarios
    try:
        cfg = _config(args)
        if args.scenario not in scenarios.SCENARIOS:
            raise ValueError(f"unknown scenario {args.scenario!r}; scenarios: {', '.join(scenarios.SCENARIOS)}")
    except (FetchdError, ValueError) as exc:
        print(f"fetchd hil: {exc}", file=sys.stderr)
        return 2
    daemon = None
    socket_path = args.socket
    state = Path(tempfile.mkdtemp(prefix="fetchd-hil-run-"))
    try:
        if socket_path is None:
            config_path = state / "hil.toml"
            config_path.write_text(config_mod.to_toml(cfg, with_docs=False))
            _say("starting `fetchd run` on the hil driver ...")
            daemon = DaemonProcess(["--state-dir", str(state)], config_path=str(config_path))
            try:
                daemon.start(ready_timeout=180.0)
            except LaunchError as exc:
                print(f"fetchd hil: the daemon did not start: {exc}", file=sys.stderr)
                return 1
            socket_path = daemon.socket_path
            _say(f"daemon ready on {socket_path}")
        with connect(socket_path, timeout=180.0) as client:
            session = scenarios.HilSession(client, cfg, socket_path)
            try:
                report = scenarios.run(session, args.scenario, args.fault)
            except ValueError as exc:
                print(f"fetchd hil: {exc}", file=sys.stderr)
                return 2
        print(report.to_json() if args.json else report.format())
        return 0 if report.passed else 1
    finally:
        if daemon is not None:
            daemon.terminate()
            daemon.close()
