"""``fetchctl``: talk to a running fetchd over its socket.

Subcommands live in a registry so that later modules (faces, map, fetch) add
theirs without editing this file::

    from fetchd.cli.fetchctl import subcommand

    @subcommand("faces", "list enrolled faces")
    def faces(args, ctl):
        ctl.emit(ctl.call("faces_list"), lambda r: "\\n".join(r["names"]))

A ``configure(parser)`` function can be passed to add arguments. Third-party
packages can also register through the ``fetchd.fetchctl`` entry-point group:
each entry point is imported (registering on import) and, if it is callable,
called with no arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Callable, TextIO

from ..daemon.instance import derived_estop_path, lock_path
from ..daemon.rpc import TOO_MANY_CLIENTS
from ..daemon.client import (FOREVER, ConnectionLost, DaemonNotRunning, PermissionDenied, RemoteError,
                             RpcClient, resolve_socket_path)

EXIT_OK = 0
EXIT_REMOTE_ERROR = 1
EXIT_USAGE = 2
EXIT_UNREACHABLE = 3
EXIT_PERMISSION = 4

EPILOG = """\
socket path: --socket, else $FETCHD_SOCKET, else /run/fetchd/fetchd.sock
(estop uses the e-stop socket beside it first: fetchd.estop.sock)

exit codes:
  0  ok
  1  the daemon returned an error (e.g. command rejected)
  2  usage error
  3  daemon not reachable (not running, stale socket, connection lost,
     or it already serves daemon.max_clients clients)
  4  permission denied (socket mode, peer allow-list, or a call above the peer's role)
"""

ENTRY_POINT_GROUP = "fetchd.fetchctl"


class UsageError(Exception):
    """A bad argument detected after parsing (exit code 2)."""


@dataclass(frozen=True)
class Subcommand:
    name: str
    help: str
    run: Callable[[argparse.Namespace, "Ctl"], int | None]
    configure: Callable[[argparse.ArgumentParser], None] | None = None


SUBCOMMANDS: dict[str, Subcommand] = {}


def register_subcommand(name: str, help: str, run: Callable[[argparse.Namespace, "Ctl"], Any],
                        configure: Callable[[argparse.ArgumentParser], None] | None = None,
                        *, replace: bool = False) -> Subcommand:
    """Add a subcommand; ``run(args, ctl)`` returns an exit code (None means 0)."""
    if name in SUBCOMMANDS and not replace:
        raise ValueError(f"fetchctl subcommand {name!r} is already registered")
    cmd = Subcommand(name, help, run, configure)
    SUBCOMMANDS[name] = cmd
    return cmd


def subcommand(name: str, help: str,
               configure: Callable[[argparse.ArgumentParser], None] | None = None):
    """Decorator form of :func:`register_subcommand`."""
    def deco(func):
        register_subcommand(name, help, func, configure)
        return func
    return deco


class Ctl:
    """What a subcommand gets: the socket path, output mode, and one lazy connection."""

    def __init__(self, socket_path: str, json_mode: bool, out: TextIO, err: TextIO) -> None:
        self.socket_path = socket_path
        self.json = json_mode
        self.out = out
        self.err = err
        self._client: RpcClient | None = None

    def client(self) -> RpcClient:
        if self._client is None:
            self._client = RpcClient.connect(self.socket_path)
        return self._client

    def call(self, method: str, params: Any = None) -> Any:
        return self.client().call(method, params)

    def emit(self, result: Any, render: Callable[[Any], str]) -> None:
        """Print ``result`` as JSON with ``--json``, else as ``render(result)``."""
        if self.json:
            print(json.dumps(result, indent=2, sort_keys=True), file=self.out)
        else:
            print(render(result), file=self.out)
        self.out.flush()

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None


# ---------------------------------------------------------------- formatting

def _num(value: Any, fmt: str = ".3f") -> str:
    return format(value, fmt) if isinstance(value, (int, float)) and not isinstance(value, bool) \
        else "?"


def format_status(st: dict[str, Any]) -> str:
    """The short aligned status block (tolerant of missing keys: older or newer daemons)."""
    rows: list[tuple[str, str]] = [("state", str(st.get("state", "?")))]
    pose = st.get("pose") or {}
    theta = pose.get("theta")
    deg = f" ({math.degrees(theta):.1f}°)" if isinstance(theta, (int, float)) else ""
    rows.append(("pose", f"x {_num(pose.get('x'))} m  y {_num(pose.get('y'))} m  "
                         f"theta {_num(theta)} rad{deg}"))
    for dev, h in (st.get("health") or {}).items():
        h = h if isinstance(h, dict) else {"state": h}
        reason = h.get("reason")
        rows.append((dev, str(h.get("state", "?")) + (f"  ({reason})" if reason else "")))
    loop = st.get("loop") or {}
    if loop:
        rows.append(("loop", f"{_num(loop.get('rate_hz'), '.1f')} Hz  "
                             f"p50 {_num(loop.get('p50_ms'), '.2f')} ms  "
                             f"p99 {_num(loop.get('p99_ms'), '.2f')} ms  "
                             f"max {_num(loop.get('max_ms'), '.2f')} ms  "
                             f"overruns {loop.get('overruns', '?')}"))
    estop = st.get("estop") or {}
    if estop.get("latched"):
        rows.append(("e-stop", f"LATCHED ({estop.get('reason') or 'no reason given'})"))
    else:
        rows.append(("e-stop", "released"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)


def _rounded(value: Any) -> Any:
    """Floats to 3 decimals for reading (``--json`` keeps full precision)."""
    if isinstance(value, float):
        return round(value, 3)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return value


def format_event(ev: dict[str, Any]) -> str:
    """One readable line per event: time, kind, then key=value pairs."""
    kind = ev.get("kind", "?")
    rest = " ".join(f"{k}={json.dumps(_rounded(v), separators=(',', ':'))}"
                    for k, v in ev.items() if k != "kind")
    return f"{time.strftime('%H:%M:%S')} {kind:<8} {rest}".rstrip()


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


# ---------------------------------------------------------------- built-in subcommands

def _status_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--watch", action="store_true",
                   help="keep refreshing on each loop/state event (Ctrl-C to quit)")


WATCH_KINDS = ["loop", "state", "fault", "estop"]
#: with --watch, refresh at least this often even if the daemon publishes nothing
WATCH_FALLBACK_S = 5.0


@subcommand("status", "show state, pose, device health, loop statistics, e-stop", _status_args)
def _status(args: argparse.Namespace, ctl: Ctl) -> int:
    if not args.watch:
        ctl.emit(ctl.call("status"), format_status)
        return EXIT_OK
    client = ctl.client()
    client.subscribe(WATCH_KINDS)
    clear = "\x1b[H\x1b[2J" if ctl.out.isatty() and not ctl.json else ""
    while True:
        status = client.call("status")
        if clear:
            ctl.out.write(clear)
        ctl.emit(status, format_status)
        if not clear and not ctl.json:
            print("", file=ctl.out)
        try:
            client.next_event(timeout=WATCH_FALLBACK_S)
        except TimeoutError:
            continue  # quiet daemon: refresh anyway, slowly
        client.drain_events()  # a burst of events needs one refresh, not many


def _drive_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("linear", type=finite_float, metavar="LINEAR", help="m/s, forward positive")
    p.add_argument("angular", type=finite_float, metavar="ANGULAR",
                   help="rad/s, counter-clockwise positive")
    p.add_argument("--duration", type=finite_float, metavar="S",
                   help="seconds (default and maximum: the daemon's command timeout)")


@subcommand("drive", "drive the base at a velocity for a short time", _drive_args)
def _drive(args: argparse.Namespace, ctl: Ctl) -> int:
    params = {"linear": args.linear, "angular": args.angular, "duration": args.duration}
    res = ctl.call("drive", params)
    ctl.emit(res, lambda r: (
        f"driving: linear {_num(r.get('linear'), '.2f')} m/s, angular "
        f"{_num(r.get('angular'), '.2f')} rad/s for {_num(r.get('duration'), '.2f')} s")
        if isinstance(r, dict) else "driving")
    return EXIT_OK


@subcommand("stop", "command zero velocity now")
def _stop(args: argparse.Namespace, ctl: Ctl) -> int:
    ctl.emit(ctl.call("stop"), lambda r: "stopped")
    return EXIT_OK


def _estop_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--reason", default="fetchctl estop", help="why (shown in status)")
    p.add_argument("--estop-socket", metavar="PATH",
                   help="the daemon's e-stop socket (default: $FETCHD_ESTOP_SOCKET, else the "
                        "socket path with .sock replaced by .estop.sock)")
    p.add_argument("--signal", action="store_true",
                   help="latch by sending SIGUSR1 to the daemon whose PID is in its lock file "
                        "(no socket needed; needs permission to signal it)")
    p.add_argument("--timeout", type=float, default=2.0,
                   help="seconds to keep trying each socket (default 2)")


@subcommand("estop", "latch the emergency stop (until 'reset'); tries the e-stop socket, "
                     "then the API socket", _estop_args)
def _estop(args: argparse.Namespace, ctl: Ctl) -> int:
    if args.signal:
        pid = signal_estop(ctl.socket_path)
        ctl.emit({"latched": True, "signalled": pid},
                 lambda r: f"sent SIGUSR1 to fetchd (pid {pid}): e-stop latching")
        return EXIT_OK
    path = args.estop_socket or os.environ.get("FETCHD_ESTOP_SOCKET") \
        or derived_estop_path(ctl.socket_path)
    try:
        with RpcClient.connect(path, timeout=args.timeout) as client:
            result = client.call("estop", {"reason": args.reason})
    except (DaemonNotRunning, ConnectionLost, TimeoutError, OSError) as exc:
        print(f"fetchctl: e-stop socket {path} unusable ({exc}); trying {ctl.socket_path}",
              file=ctl.err)
        result = ctl.call("estop", {"reason": args.reason})
    ctl.emit(result, lambda r: f"e-stop latched: {r.get('reason', args.reason)}")
    return EXIT_OK


def signal_estop(socket_path: str) -> int:
    """SIGUSR1 to the daemon holding the instance lock beside ``socket_path``; returns its PID."""
    lock = lock_path({"daemon": {"socket": socket_path}})
    try:
        text = open(lock, encoding="ascii", errors="replace").read().strip()
    except OSError as exc:
        raise DaemonNotRunning(socket_path, f"cannot read the daemon's PID from {lock}: "
                                            f"{exc.strerror or exc}") from None
    if not text.isdigit():
        raise DaemonNotRunning(socket_path, f"{lock} holds no PID: the daemon is not running")
    pid = int(text)
    try:
        os.kill(pid, signal.SIGUSR1)
    except ProcessLookupError:
        raise DaemonNotRunning(socket_path, f"fetchd pid {pid} (from {lock}) is gone") from None
    except PermissionError:
        raise PermissionDenied(f"not allowed to signal fetchd pid {pid}; as root: "
                               "systemctl kill -s USR1 fetchd") from None
    return pid


@subcommand("reset", "release a latched emergency stop")
def _reset(args: argparse.Namespace, ctl: Ctl) -> int:
    ctl.emit(ctl.call("reset_estop"), lambda r: "e-stop released")
    return EXIT_OK


def _events_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--kind", action="append", metavar="K", dest="kinds",
                   help="only this event kind (repeatable), e.g. state, fault, loop")


@subcommand("events", "print events as they happen (Ctrl-C to quit)", _events_args)
def _events(args: argparse.Namespace, ctl: Ctl) -> int:
    client = ctl.client()
    client.subscribe(args.kinds)
    for ev in client.iter_events(timeout=FOREVER):
        if ctl.json:
            print(json.dumps(ev, separators=(",", ":")), file=ctl.out)
        else:
            print(format_event(ev), file=ctl.out)
        ctl.out.flush()
    return EXIT_OK


# ---------------------------------------------------------------- main

#: fetchd's own subcommand modules beyond the core (imported, so no reinstall is needed)
BUILTIN_EXTENSIONS = ("fetchd.cli.nav_cmd", "fetchd.cli.manip_cmd", "fetchd.cli.mission_cmd", "fetchd.cli.faces_cmd")


#: built-in commands that must not wait for plug-in discovery (an entry-point scan of every
#: installed distribution, ~10 ms idle and far more on a loaded machine): the e-stop
FAST_PATH = frozenset({"estop"})


def _command_of(argv: list[str]) -> str | None:
    """The subcommand word in ``argv`` (skipping the global options), or None."""
    it = iter(argv)
    for token in it:
        if token == "--socket":
            next(it, None)
        elif not token.startswith("-"):
            return token
    return None


def _load_plugins(err: TextIO) -> None:
    import importlib
    for name in BUILTIN_EXTENSIONS:
        importlib.import_module(name)
    try:
        eps = metadata.entry_points(group=ENTRY_POINT_GROUP)
    except Exception as exc:  # a broken environment must not break the built-ins
        print(f"fetchctl: warning: cannot list {ENTRY_POINT_GROUP} plug-ins: {exc}", file=err)
        return
    for ep in eps:
        try:
            obj = ep.load()
            if callable(obj):
                obj()
        except Exception as exc:
            print(f"fetchctl: warning: plug-in {ep.name!r} ({ep.value}) failed to load: {exc}",
                  file=err)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fetchctl", description="Control a running fetchd over its Unix socket.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--socket", metavar="PATH",
                        help="daemon socket (default: $FETCHD_SOCKET or /run/fetchd/fetchd.sock)")
    parser.add_argument("--json", action="store_true", help="print raw JSON results")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for cmd in SUBCOMMANDS.values():
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help, epilog=EPILOG,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        if cmd.configure is not None:
            cmd.configure(p)
        p.set_defaults(_cmd=cmd)
    return parser


def main(argv: list[str] | None = None, out: TextIO | None = None,
         err: TextIO | None = None) -> int:
    """Run fetchctl; returns the exit code (see EPILOG). ``out``/``err`` default to stdio."""
    out = out or sys.stdout
    err = err or sys.stderr
    if _command_of(sys.argv[1:] if argv is None else argv) not in FAST_PATH:
        _load_plugins(err)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0) if isinstance(exc.code, int) else EXIT_USAGE
    cmd: Subcommand | None = getattr(args, "_cmd", None)
    if cmd is None:
        parser.print_usage(err)
        print("fetchctl: error: a command is required (try fetchctl --help)", file=err)
        return EXIT_USAGE
    ctl = Ctl(resolve_socket_path(args.socket), args.json, out, err)
    try:
        return int(cmd.run(args, ctl) or EXIT_OK)
    except UsageError as exc:
        print(f"fetchctl: error: {exc}", file=err)
        return EXIT_USAGE
    except DaemonNotRunning as exc:
        print(f"fetchctl: {exc}", file=err)
        return EXIT_UNREACHABLE
    except PermissionDenied as exc:
        print(f"fetchctl: {exc}", file=err)
        return EXIT_PERMISSION
    except RemoteError as exc:
        print(f"fetchctl: {cmd.name}: {exc.message}", file=err)
        # "too many clients" is about reaching the daemon, not about the command
        return EXIT_UNREACHABLE if exc.code == TOO_MANY_CLIENTS else EXIT_REMOTE_ERROR
    except (ConnectionLost, TimeoutError) as exc:
        print(f"fetchctl: {exc}", file=err)
        return EXIT_UNREACHABLE
    except KeyboardInterrupt:
        return EXIT_OK  # --watch and events end with Ctrl-C; that is success
    except BrokenPipeError:
        return EXIT_OK  # e.g. `fetchctl events | head`: the reader left
    finally:
        ctl.close()


if __name__ == "__main__":
    sys.exit(main())
