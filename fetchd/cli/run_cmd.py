"""``fetchd run`` (the daemon), ``fetchd check-config`` and ``fetchd drivers``."""

from __future__ import annotations

import argparse
import logging
import os
import queue
import signal
import sys
from pathlib import Path

from .. import config as config_mod
from ..drivers import registry
from ..errors import FetchdError
from .commands import command

log = logging.getLogger("fetchd")


def _run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="PATH", help="TOML config file (default: built-in defaults)")
    p.add_argument("--driver", metavar="NAME", help="use this driver for every device")
    p.add_argument("--socket", metavar="PATH", help="Unix socket path (overrides daemon.socket)")
    p.add_argument("--log-level", choices=config_mod.LOG_LEVELS, help="override daemon.log_level")
    p.add_argument("--state-dir", metavar="DIR", help="override daemon.state_dir (map pictures go here)")
    p.add_argument("--world", help="simulator world: home-1 or random (overrides sim.world)")
    p.add_argument("--seed", type=int, help="simulator seed for --world random (overrides sim.seed)")
    p.add_argument("--nav", choices=("mapped", "vision"), help="navigation mode (overrides navigation.mode)")


def overrides_from_args(args: argparse.Namespace) -> dict:
    """Command-line flags as a config overlay (validated like a file)."""
    over: dict = {}
    if getattr(args, "driver", None):
        over["drivers"] = {"default": args.driver, "camera": "", "base": "", "head": "", "arm": ""}
    if getattr(args, "socket", None):
        over.setdefault("daemon", {})["socket"] = args.socket
    if getattr(args, "log_level", None):
        over.setdefault("daemon", {})["log_level"] = args.log_level
    if getattr(args, "state_dir", None):
        over.setdefault("daemon", {})["state_dir"] = str(Path(args.state_dir).resolve())
    if getattr(args, "world", None):
        over.setdefault("sim", {})["world"] = args.world
    if getattr(args, "seed", None) is not None:
        over.setdefault("sim", {})["seed"] = args.seed
    if getattr(args, "nav", None):
        over.setdefault("navigation", {})["mode"] = args.nav
    return over


@command("run", "run the daemon in the foreground (what systemd starts)", _run_args)
def run(args: argparse.Namespace) -> int:
    from ..daemon.app import Daemon
    from ..daemon.logs import setup_logging
    from ..daemon.systemd import activation_socket

    try:
        cfg = config_mod.load(args.config, overrides_from_args(args))
    except FetchdError as exc:
        print(f"fetchd: {exc}", file=sys.stderr)
        return 2
    setup_logging(cfg["daemon"]["log_level"])
    # Signals only enqueue (SimpleQueue.put is safe in a handler) and, for a stop, refuse
    # motion at once; the main thread acts on them. SIGHUP is a clean stop like SIGTERM
    # (a robot must not pick up half a config mid-motion; restart to apply a new one).
    # SIGUSR1 latches the e-stop without the socket (``systemctl kill -s USR1 fetchd``).
    signals: queue.SimpleQueue[int] = queue.SimpleQueue()
    holder: list = []

    def on_signal(signum, _frame):
        if signum != signal.SIGUSR1 and holder:
            holder[0].begin_shutdown(f"shutting down ({signal.Signals(signum).name})")
        signals.put(signum)

    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGUSR1):
        signal.signal(sig, on_signal)
    try:
        listen_socket = activation_socket()
    except FetchdError as exc:
        log.error("%s", exc)
        return 1
    daemon = Daemon(cfg, listen_socket=listen_socket)
    holder.append(daemon)
    try:
        daemon.start()
    except FetchdError as exc:
        log.error("start-up failed: %s", exc)
        return 1
    return_code = 0
    try:
        while True:
            try:
                signum = signals.get(timeout=0.5)
            except queue.Empty:
                if daemon.robot is not None and not daemon.robot.loop.running:
                    log.error("control loop ended unexpectedly: %s", daemon.robot.loop.error)
                    return_code = 1
                    break
                continue
            name = signal.Signals(signum).name
            if signum == signal.SIGUSR1:
                log.warning("received SIGUSR1: latching the e-stop")
                daemon.robot.estop("e-stop by signal (SIGUSR1)")
                continue
            log.info("received %s; shutting down", name)
            break
    finally:
        daemon.shutdown()
    _exit_now(return_code)
    return return_code


def _exit_now(code: int) -> None:
    """End the process without the interpreter's teardown, once the daemon has shut down.

    Everything the daemon holds — drivers, sockets, the journal, the instance lock —
    is released by :meth:`~fetchd.daemon.app.Daemon.shutdown` itself. What the
    teardown would add is the destruction of native libraries' globals (gtsam,
    dlib, onnxruntime, numba, OpenCV): seconds on a loaded machine, against
    systemd's stop budget, and the place where native libraries with threads of
    their own abort the process (``terminate called without an active exception``).
    """
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _check_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", help="TOML config file to validate")


@command("check-config", "validate a config file and print the effective config", _check_args)
def check_config(args: argparse.Namespace) -> int:
    try:
        cfg = config_mod.load(args.path)
        registry.driver_choice(cfg)
        for kind, name in registry.driver_choice(cfg).items():
            registry.load_provider_class(name)
    except FetchdError as exc:
        print(f"fetchd: {exc}", file=sys.stderr)
        return 2
    print(f"# {args.path}: valid; effective config follows")
    print(config_mod.to_toml(cfg))
    return 0


@command("drivers", "list the known drivers")
def drivers(args: argparse.Namespace) -> int:
    for name, summary in sorted(registry.available().items()):
        print(f"{name:12s} {summary}")
    return 0


def _defaults_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--markdown", action="store_true", help="print the README's reference table instead")


@command("config-defaults", "print the built-in default config, documented (this is etc/fetchd.toml)",
         _defaults_args)
def config_defaults(args: argparse.Namespace) -> int:
    if args.markdown:
        print(config_mod.markdown_reference(), end="")
    else:
        print(config_mod.HEADER + config_mod.to_toml(config_mod.defaults()), end="")
    return 0
