"""fetchctl's manipulation subcommands: pick, grasp, place, release, arm.

Each starts a manipulation job (the daemon's ``pick``, ``grasp``, ``place``,
``release`` and ``arm_pose`` methods return at once) and, unlike the
navigation commands, waits for it by default: progress lines (phase, note) as
the ``manipulation`` events arrive, then one summary line with the result, its
cause (:class:`fetchd.manipulation.outcome.Cause`) beside the reason, the grasp
attempts and the grasp picture. It exits 0 on ``held`` / ``placed`` /
``reached`` and 1 (:data:`fetchd.cli.nav_cmd.EXIT_FAILED`) on ``not_held`` /
``failed``. With ``--json`` only the final event is printed (one document).
``--no-wait`` returns once the job has started, as the navigation commands do
without ``--wait``. Ctrl-C while waiting cancels the job
(``cancel_manipulation``: the arm holds where it is).
"""

from __future__ import annotations

import argparse

from ..daemon.client import ConnectionLost, RpcClient
from ..targets import SYNTAX, Kind, Target, TargetError
from .fetchctl import EXIT_OK, Ctl, UsageError, finite_float, subcommand
from .nav_cmd import EXIT_FAILED

#: the arm's named poses (fetchd.manipulation.poses.POSE_NAMES, not imported: it pulls in numpy)
POSES = ("stow", "carry", "handover")
#: final results that end a command with exit 0
SUCCESS = frozenset({"held", "placed", "reached"})
#: while waiting, a quiet spell this long asks the daemon for the job's state (an event lost
#: to a slow read, or a long search during pick); the daemon's job_timeout ends every job
QUIET_POLL_S = 5.0


def _wait_args(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--wait", dest="wait", action="store_true", default=True,
                   help="wait for the result, printing progress (the default); exit 1 unless it "
                        "ends held, placed or reached")
    g.add_argument("--no-wait", dest="wait", action="store_false",
                   help="return once the job has started (follow it with "
                        "`fetchctl events --kind manipulation`)")


def target_arg(text: str) -> str:
    """A target as the daemon reads it (checked here so a typo is refused before anything is sent)."""
    try:
        Target.parse(text)
    except TargetError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _started(method: str, res: dict) -> str:
    job = (res.get("job") or {}) if isinstance(res, dict) else {}
    what = job.get("target") or job.get("pose")
    return f"{method}: started {job.get('job', method)}" + (f" ({what})" if what else "")


def _run(ctl: Ctl, method: str, params: dict, wait: bool) -> int:
    client = ctl.client()
    if wait:   # pick's first phase is navigation's search and approach: follow that too
        client.subscribe(["manipulation", "navigation"] if method == "pick" else ["manipulation"])
    res = ctl.call(method, params)
    if not wait:
        ctl.emit(res, lambda r: _started(method, r))
        return EXIT_OK
    if not ctl.json:
        print(_started(method, res), file=ctl.out, flush=True)
    kind = ((res.get("job") or {}) if isinstance(res, dict) else {}).get("job", method)
    before = res.get("last_picture") if isinstance(res, dict) else None
    try:
        ev = _follow(ctl, client, kind)
    except KeyboardInterrupt:
        print(f"fetchctl: interrupted: cancelling the {kind} job", file=ctl.err, flush=True)
        ev = _cancel(client, kind)
    ctl.emit(ev, lambda e: format_result(e, stale_picture=before))
    return EXIT_OK if ev.get("result") in SUCCESS else EXIT_FAILED


def _follow(ctl: Ctl, client: RpcClient, kind: str) -> dict:
    """The final event of the ``kind`` job just started, printing its progress on the way.

    Events before this job's ``started`` (the end of a job it replaced) are not its own;
    navigation's progress is shown while a pick is in its approach phase.
    """
    ours = approaching = False
    while True:
        try:
            ev = client.next_event(timeout=QUIET_POLL_S)
        except TimeoutError:
            ev = {"kind": "quiet"}
        if ev.get("kind") in ("quiet", "overflow"):   # events may have been lost: ask
            final = _ended(client.call("manipulation"), kind)
            if final is not None:
                return final
            continue
        if ev.get("kind") == "navigation":
            if approaching and ev.get("state") in ("progress", "fallback") and ev.get("note") \
                    and not ctl.json:
                print(f"  approach: {ev['note']}", file=ctl.out, flush=True)
            continue
        if ev.get("kind") != "manipulation":
            continue
        if ev.get("state") == "started":
            ours = ev.get("job") == kind
            approaching = ours and ev.get("phase") == "approach"
        elif ours and "result" in ev:
            return ev
        elif ours and ev.get("state") == "progress":
            approaching = False
            if not ctl.json:
                print(f"  {format_progress(ev)}", file=ctl.out, flush=True)


def _ended(status: dict, kind: str) -> dict | None:
    """From a ``manipulation`` status: the result of the ``kind`` job if it is over, else None."""
    job = status.get("job") if isinstance(status, dict) else None
    if job is not None and job.get("job") == kind:
        return None
    last = status.get("last_result") if isinstance(status, dict) else None
    if last and last.get("job") == kind:
        return last
    raise ConnectionLost(f"the {kind} job ended but fetchd's manipulation status does not say how "
                         f"(now: {(job or {}).get('job', 'no job')})")


def _cancel(client: RpcClient, kind: str) -> dict:
    """Ctrl-C: cancel the job and return its final event (queued during the call), or the status's."""
    status = client.call("cancel_manipulation")
    for ev in reversed(client.drain_events()):
        if ev.get("kind") == "manipulation" and ev.get("job") == kind and "result" in ev:
            return ev
    return _ended(status, kind) or {}


def format_progress(ev: dict) -> str:
    """``plan (attempt 2): yaw 30°, opening 6.1 cm``."""
    attempt = ev.get("attempt")
    return (str(ev.get("phase", "?")) + (f" (attempt {attempt})" if isinstance(attempt, int) and attempt > 1
                                          else "") + (f": {ev['note']}" if ev.get("note") else ""))


def format_result(ev: dict, stale_picture: str | None = None) -> str:
    """``grasp failed (not_found): ...; 0 attempts; picture /var/lib/fetchd/maps/grasp-….png``.

    The daemon reports its latest grasp picture with every result; one equal to
    ``stale_picture`` (the latest before this job began) is an older job's, and not shown.
    """
    job = ev.get("job", "?")
    line = f"{job} {ev.get('result', '?')}" + (f" ({ev['cause']})" if ev.get("cause") else "") \
        + f": {ev.get('reason', '')}"
    attempts = ev.get("attempts") or []
    if attempts or job in ("grasp", "pick"):
        line += f"; {len(attempts)} attempt" + ("" if len(attempts) == 1 else "s")
    picture = ev.get("picture")
    if picture and picture != stale_picture:
        line += f"; picture {picture}"
    return line


def _target_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("target", type=target_arg, help=SYNTAX.replace("%", "%%"))
    _wait_args(p)


@subcommand("pick", "search for an object, approach it and grasp it", _target_args)
def _pick(args: argparse.Namespace, ctl: Ctl) -> int:
    return _run(ctl, "pick", {"target": args.target}, args.wait)


@subcommand("grasp", "grasp an object from where the robot is (in view or nearby)", _target_args)
def _grasp(args: argparse.Namespace, ctl: Ctl) -> int:
    return _run(ctl, "grasp", {"target": args.target}, args.wait)


def _place_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--x", type=finite_float, metavar="X", help="surface point, base frame x (forward), m")
    p.add_argument("--y", type=finite_float, metavar="Y", help="surface point, base frame y (left), m")
    p.add_argument("--z", type=finite_float, metavar="Z", help="surface height above the floor, m")
    p.add_argument("--target", type=target_arg, metavar="tag:ID",
                   help="a tag bin to drop the object into, 'tag:ID' (or a destination name)")
    _wait_args(p)


@subcommand("place", "put the held object on a surface point (--x --y --z) or into a tag bin "
                     "(--target tag:ID), and open", _place_args)
def _place(args: argparse.Namespace, ctl: Ctl) -> int:
    coords = {"x": args.x, "y": args.y, "z": args.z}
    given = [k for k, v in coords.items() if v is not None]
    if args.target is not None:
        if given:
            raise UsageError("place takes either --x --y --z or --target, not both")
        if Target.parse(args.target).kind is Kind.PERSON:
            raise UsageError(f"place --target {args.target!r}: must be a tag bin, 'tag:ID'")
        return _run(ctl, "place", {"target": args.target}, args.wait)
    if len(given) != 3:
        missing = ", ".join(f"--{k}" for k, v in coords.items() if v is None)
        raise UsageError(f"place needs --x, --y and --z (the surface point in the base frame, m) "
                         f"or --target tag:ID; missing {missing}")
    return _run(ctl, "place", coords, args.wait)


@subcommand("release", "let go of a held-out object (mission hand-over), else open the gripper", _wait_args)
def _release(args: argparse.Namespace, ctl: Ctl) -> int:
    return _run(ctl, "release", {}, args.wait)


def _arm_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("pose", choices=POSES, help="the named pose")
    _wait_args(p)


@subcommand("arm", "move the arm to a named pose (stow, carry, handover)", _arm_args)
def _arm(args: argparse.Namespace, ctl: Ctl) -> int:
    return _run(ctl, "arm_pose", {"name": args.pose}, args.wait)

