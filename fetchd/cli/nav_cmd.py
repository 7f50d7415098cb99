"""fetchctl's navigation subcommands: explore, goto, approach, home, set-home, cancel, map.

They start a job and return at once (the daemon reports progress as
``navigation`` events, which ``fetchctl events --kind navigation`` follows);
``--wait`` stays until the job's final ``reached`` / ``failed`` event, printing
its cause (:class:`fetchd.navigation.outcome.Cause`) beside the reason, and exits
1 on ``failed``. ``map --out`` writes the daemon's current occupancy grid picture.
"""

from __future__ import annotations

import argparse
import base64
from pathlib import Path

from ..daemon.client import FOREVER
from ..targets import SYNTAX
from .fetchctl import EXIT_OK, Ctl, finite_float, subcommand

EXIT_FAILED = 1


def _wait_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--wait", action="store_true", help="wait for the result; exit 1 if it failed")


def _run(ctl: Ctl, method: str, params: dict, wait: bool) -> int:
    client = ctl.client()
    if wait:
        client.subscribe(["navigation"])
    res = ctl.call(method, params)
    job = (res.get("job") or {}) if isinstance(res, dict) else {}
    ctl.emit(res, lambda r: f"{method}: started {job.get('job', '')} ({job.get('mode', '')} mode)")
    if not wait:
        return EXIT_OK
    while True:
        ev = client.next_event(timeout=FOREVER)
        if ev.get("kind") == "navigation" and "result" in ev:
            ctl.emit(ev, format_result)
            return EXIT_OK if ev["result"] == "reached" else EXIT_FAILED
        if ev.get("state") in ("progress", "fallback") and not ctl.json:
            print(f"  {ev.get('note')}", file=ctl.out, flush=True)


def format_result(ev: dict) -> str:
    """``approach failed (not_found, mapped mode): the home is explored ...; map …``."""
    before = ev.get("fallback_from") or {}
    why = ", ".join(w for w in (ev.get("cause"), f"{ev['mode']} mode" if ev.get("mode") else None,
                                f"after mapped mode: {before.get('cause')}" if before else None) if w)
    return (f"{ev['job']} {ev['result']}" + (f" ({why})" if why else "") + f": {ev['reason']}"
            + (f"; map {ev['map']}" if ev.get("map") else ""))


def _explore_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", nargs="?", default="start", choices=("start", "pause", "resume", "cancel"))
    _wait_arg(p)


@subcommand("explore", "explore the home (start, pause, resume, cancel)", _explore_args)
def _explore(args: argparse.Namespace, ctl: Ctl) -> int:
    return _run(ctl, "explore", {"action": args.action}, args.wait and args.action == "start")


def _goto_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("x", type=finite_float, help="world x, m")
    p.add_argument("y", type=finite_float, help="world y, m")
    _wait_arg(p)


@subcommand("goto", "plan and drive to a map position", _goto_args)
def _goto(args: argparse.Namespace, ctl: Ctl) -> int:
    return _run(ctl, "goto", {"x": args.x, "y": args.y}, args.wait)


def _approach_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("target", help=SYNTAX.replace("%", "%%"))
    p.add_argument("--mode", choices=("mapped", "vision"), help="navigation mode (default: the daemon's)")
    _wait_arg(p)


@subcommand("approach", "search for an object, tag bin or person and approach it", _approach_args)
def _approach(args: argparse.Namespace, ctl: Ctl) -> int:
    return _run(ctl, "approach", {"target": args.target, "mode": args.mode}, args.wait)


@subcommand("home", "return to the home pose", _wait_arg)
def _home(args: argparse.Namespace, ctl: Ctl) -> int:
    return _run(ctl, "home", {}, args.wait)


@subcommand("set-home", "record the current pose as home")
def _set_home(args: argparse.Namespace, ctl: Ctl) -> int:
    ctl.emit(ctl.call("set_home"), lambda r: f"home set to ({r['home']['x']:.2f}, {r['home']['y']:.2f})")
    return EXIT_OK


@subcommand("cancel", "cancel the fetch mission (and its queue) if one runs, else the navigation job")
def _cancel(args: argparse.Namespace, ctl: Ctl) -> int:
    ctl.emit(ctl.call("cancel"), lambda r: "cancelled")
    return EXIT_OK


def _map_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="PNG", help="where to write the map picture")


@subcommand("map", "save the daemon's occupancy grid as a picture", _map_args)
def _map(args: argparse.Namespace, ctl: Ctl) -> int:
    res = ctl.call("map")
    out = Path(args.out)
    out.write_bytes(base64.b64decode(res["png_base64"]))
    ctl.emit({"out": str(out), "bytes": res["bytes"], "last_saved": res.get("last_saved")},
             lambda r: f"map written to {r['out']} ({r['bytes']} bytes)")
    return EXIT_OK
