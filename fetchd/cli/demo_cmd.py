"""``fetchd demo``: the README's main job — a whole fetch — against a real daemon process.

It starts ``fetchd run`` as a child (exactly what systemd runs) on a private
socket, waits for READY=1, and in the simulator gives it a command: by default
"bring the banana to the banana bin" in ``home-1``, or ``--say "..."``,
``--wav FILE``, ``--object X --to Y``. It prints each mission phase as it
goes, then checks the delivery against the simulator's ground truth (the
object on the floor near home, in the bin's footprint, or by the person, and
not in the gripper), and names the job's report and pictures. The real YOLO
model is used when ``--model`` names one, the config sets one, or one is in
the model directory ``fetchd model export`` writes to; otherwise the sim's
ground-truth detector, which the demo says loudly. With a driver that has no
world (``fake``) it drives a metre and a quarter turn through the socket.
Either way it prints the daemon's status and stops it with SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from .commands import command

MISSION_TIMEOUT = 900.0   # wall seconds
DEFAULT_SAY = "bring the banana to the banana bin"
#: the demo names home-1's bin (tag 0) so a command can say "the banana bin"
DEMO_BINS = [{"id": 0, "name": "banana bin"}]


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--driver", default="sim", help="driver for every device (default: sim)")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--say", metavar="TEXT", help=f'the command in words (default: "{DEFAULT_SAY}")')
    what.add_argument("--wav", metavar="FILE", help="a recorded spoken command (WAV) to listen to")
    what.add_argument("--object", help="the object to fetch (with --to): banana, cup, bottle ...")
    p.add_argument("--to", default=None, help="with --object: home (default), a person, tag:ID or a bin's name")
    p.add_argument("--nav", choices=("mapped", "vision"), default="mapped", help="navigation mode")
    p.add_argument("--world", default="home-1", help="simulator world (home-1 or random)")
    p.add_argument("--seed", type=int, default=1, help="seed for --world random")
    p.add_argument("--model", help="YOLO .onnx model (default: perception.model, else the model directory)")
    p.add_argument("--out", default="fetchd-demo", help="the daemon's state directory (journal, reports, pictures)")
    p.add_argument("--config", metavar="PATH", help="config file for the daemon")


def _say(text: str) -> None:
    print(f"[demo] {text}", flush=True)


@command("demo", "start a daemon and run the main job: a whole fetch in the simulated home", _args)
def demo(args: argparse.Namespace) -> int:
    from ..daemon.client import connect
    from ..daemon.launcher import DaemonProcess, LaunchError
    from .fetchctl import format_status

    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    run_args = ["--driver", args.driver, "--state-dir", str(out)]
    config_path = args.config
    if args.driver == "sim":
        run_args += ["--world", args.world, "--seed", str(args.seed), "--nav", args.nav]
        config_path = _demo_config(out, args)
    _say(f"starting `fetchd run {' '.join(run_args)}` on a private socket ...")
    daemon = DaemonProcess(run_args, config_path=config_path)
    try:
        try:
            daemon.start()
        except LaunchError as exc:
            print(f"fetchd demo: the daemon did not start: {exc}", file=sys.stderr)
            return 1
        _say(f"daemon ready (READY=1) on {daemon.socket_path}")
        with connect(daemon.socket_path, timeout=60.0) as client:
            ok = _fetch(client, args) if args.driver == "sim" else _drive(client)
            print(format_status(client.call("status")))
        code = daemon.terminate()
        stopping = any("STOPPING=1" in m for m in daemon.messages)
        _say(f"daemon stopped with exit code {code}"
             + (" after STOPPING=1" if stopping else " (no STOPPING=1 seen)"))
        return 0 if (code == 0 and ok) else 1
    finally:
        daemon.close()


def _demo_config(out: Path, args: argparse.Namespace) -> str:
    """A config for the demo daemon: the user's file (if any) with the demo's bin name and model."""
    from .. import config as config_mod
    from ..perception.model_tools import find_model
    cfg = config_mod.load(args.config)
    if not cfg["tags"]["destinations"]:
        cfg["tags"]["destinations"] = DEMO_BINS
    model = args.model or cfg["perception"]["model"] or (str(find_model()) if find_model() else "")
    cfg["perception"]["model"] = str(Path(model).resolve()) if model else ""
    if not model and not args.config:
        # ground truth needs no detail to detect: a quarter of the pixels renders 4x faster, which
        # keeps the whole fetch to a minute or two (the re-centring thresholds keep their angles)
        cfg["sim"]["camera_width"], cfg["sim"]["camera_height"] = 320, 240
        nav = cfg["navigation"]
        nav["drift_stop_px"], nav["drift_resume_px"] = nav["drift_stop_px"] // 2, nav["drift_resume_px"] // 2
    path = out / "demo.toml"
    path.write_text(config_mod.to_toml(cfg, with_docs=False))
    return str(path)


def _fetch(client, args: argparse.Namespace) -> bool:
    status = client.call("status")
    detector = status.get("perception", {}).get("detector") or {}
    backend = str(detector.get("backend", ""))
    if "ground" in backend or "truth" in backend:
        _say("!!! NO YOLO MODEL: detections are the SIMULATOR'S GROUND TRUTH, not vision "
             "(pass --model, set perception.model, or `fetchd model export`) !!!")
    else:
        _say(f"detector: {backend}" + (f" ({detector.get('note')})" if detector.get("note") else ""))
    truth0 = client.call("sim_truth")
    # one connection for calls and events: a subscribed one is never closed as idle, and the
    # mission takes minutes
    events = client
    events.subscribe(["mission", "fault", "estop"])
    if args.wav:
        started = client.call("listen", {"wav": str(Path(args.wav).resolve())})
        _say(f"heard: {started['transcript']['text']!r}")
    elif args.object:
        started = client.call("fetch", {"object": args.object, "to": args.to})
    else:
        started = client.call("command", {"text": args.say or DEFAULT_SAY})
    job = started["job"]
    _say(f"job {job}: {started['says']} ({args.world}, {args.nav} mode)")
    t0 = time.monotonic()
    outcome = None
    while outcome is None:
        if time.monotonic() - t0 > MISSION_TIMEOUT:
            client.call("cancel", {"reason": "demo timeout"})
            _say(f"gave up after {MISSION_TIMEOUT:.0f} s")
            return False
        try:
            ev = events.next_event(timeout=10.0)
        except TimeoutError:
            continue
        if ev["kind"] in ("fault", "estop"):
            _say(f"{ev['kind']}: {ev.get('reason')}")
        elif ev.get("job") == job and ev.get("phase"):
            why = (ev.get("detail") or {}).get("why", "")
            _say(f"t={time.monotonic() - t0:6.1f}s  {ev['phase']:<13} {why}")
            outcome = ev.get("outcome")
        elif ev.get("job") == job and ev.get("state") == "recovery":
            _say(f"   recovery: {ev.get('recovery')} ({ev.get('detail', '')})")
    report = None
    try:
        ev = events.next_event(timeout=10.0)
        report = ev.get("report") if ev.get("state") == "report" else None
    except TimeoutError:
        pass
    _say(f"mission {outcome['result']} ({outcome['cause']}): {outcome['reason']}")
    delivered = _check_delivery(client, started["command"], truth0)
    if report:
        _say(f"report: {report}/summary.json")
        try:
            summary = json.loads(Path(report, "summary.json").read_text())
            for pic in summary.get("pictures", []):
                _say(f"picture: {report}/{pic}")
        except (OSError, ValueError):
            pass
    return outcome["result"] == "done" and delivered


def _check_delivery(client, command: dict, truth0: dict) -> bool:
    """The delivery judged on ground truth (:mod:`fetchd.sim_driver.delivery`): where the object is
    now, and that it was let go."""
    from ..sim_driver.delivery import judge_delivery, settled_truth
    verdict = judge_delivery(command, truth0, settled_truth(lambda: client.call("sim_truth")))
    _say(f"ground truth: {verdict.verdict}")
    return verdict.delivered


def _drive(client) -> bool:
    start = client.call("status")["pose"]
    _say("driving 1 m forward at 0.3 m/s ...")
    _drive_until(client, 0.3, 0.0, lambda s: math.hypot(s["pose"]["x"] - start["x"],
                                                         s["pose"]["y"] - start["y"]) >= 1.0)
    theta0 = client.call("status")["pose"]["theta"]
    _say("turning 90 degrees left ...")
    _drive_until(client, 0.0, 0.8, lambda s: _angle(s["pose"]["theta"] - theta0) >= math.pi / 2 - 0.02)
    return True


def _drive_until(client, linear: float, angular: float, done, timeout: float = 60.0) -> dict:
    """Renew a short drive command until ``done(status)``, closing the loop on the daemon's odometry."""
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


def _angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))
