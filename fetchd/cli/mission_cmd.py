"""fetchctl's mission subcommands: fetch, say, listen, mission, jobs, resume.

``fetch banana --to alice``, ``say "bring me the banana"`` and ``listen [--wav F]``
start a mission (or queue it) and return at once; ``--wait`` follows its
``mission`` events, printing each phase as it goes, and exits 0 on DONE and 1
otherwise. Ctrl-C while waiting cancels the mission. ``jobs`` reads the
journal (``jobs 7`` shows one job's phases and durations). ``cancel`` and
``release`` (in the navigation and manipulation commands) reach the mission
while one runs.
"""

from __future__ import annotations

import argparse

from ..daemon.client import FOREVER
from .fetchctl import EXIT_OK, Ctl, finite_float, subcommand
from .nav_cmd import EXIT_FAILED


#: seconds a listen call may take beyond its recording (decoding, and a loaded machine)
LISTEN_SLACK_S = 60.0


def _wait_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--wait", action="store_true", help="follow the mission to its end; exit 1 unless DONE")


def _start(ctl: Ctl, method: str, params: dict, wait: bool) -> int:
    client = ctl.client()
    if wait:
        client.subscribe(["mission"])
    res = ctl.call(method, params)
    heard = (res.get("transcript") or {}).get("text") if isinstance(res, dict) else None
    ctl.emit(res, lambda r: (f"heard {heard!r}: " if heard is not None else "")
             + f"job {r['job']}: {r['says']}" + (" (queued)" if r.get("queued") else ""))
    if not wait:
        return EXIT_OK
    job = res["job"]
    try:
        while True:
            ev = client.next_event(timeout=FOREVER)
            if ev.get("kind") != "mission" or ev.get("job") != job:
                continue
            if ev.get("phase") and not ctl.json:
                print(f"  {ev['phase']:<13} {ev.get('detail', {}).get('why', '')}", file=ctl.out, flush=True)
            if ev.get("outcome"):
                out = ev["outcome"]
                ctl.emit(ev, lambda e: f"job {job} {out['result']} ({out['cause']}): {out['reason']}")
                return EXIT_OK if out["result"] == "done" else EXIT_FAILED
    except KeyboardInterrupt:
        ctl.call("cancel", {"reason": "fetchctl interrupted"})
        print(f"fetchctl: interrupted: mission job {job} cancelled", file=ctl.err, flush=True)
        return EXIT_FAILED


def _fetch_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("object", help="the object's class: banana, cup, bottle ...")
    p.add_argument("--to", default=None, help="home (default), a person's name, tag:ID or a bin's name")
    _wait_arg(p)


@subcommand("fetch", "fetch an object and deliver it (home, --to PERSON, --to tag:ID)", _fetch_args)
def _fetch(args: argparse.Namespace, ctl: Ctl) -> int:
    return _start(ctl, "fetch", {"object": args.object, "to": args.to}, args.wait)


def _say_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("text", help='the command in words, e.g. "bring me the banana"')
    _wait_arg(p)


@subcommand("say", "give a command in words, as spoken (parsed by the daemon)", _say_args)
def _say(args: argparse.Namespace, ctl: Ctl) -> int:
    return _start(ctl, "command", {"text": args.text}, args.wait)


def _listen_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--wav", default=None, help="a WAV file on the robot instead of the microphone")
    p.add_argument("--seconds", type=finite_float, default=None, help="longest recording, s")
    _wait_arg(p)


@subcommand("listen", "record a spoken command (or read --wav) and start its mission", _listen_args)
def _listen(args: argparse.Namespace, ctl: Ctl) -> int:
    import os
    from ..daemon.client import RpcClient
    wav = os.path.abspath(args.wav) if args.wav else None   # the daemon's working directory is not ours
    # the reply comes after the recording and the decoding: allow for both, not a status call's 10 s
    ctl._client = RpcClient.connect(ctl.socket_path, timeout=(args.seconds or 60.0) + LISTEN_SLACK_S)
    return _start(ctl, "listen", {"wav": wav, "seconds": args.seconds}, args.wait)


@subcommand("mission", "the current mission: job, phase, queue")
def _mission(args: argparse.Namespace, ctl: Ctl) -> int:
    def render(r: dict) -> str:
        m = r.get("mission")
        if not m:
            return "no mission" + (f" (interrupted jobs: {r['interrupted']})" if r.get("interrupted") else "")
        text = f"job {m['job']} {m['phase']}" + (" (paused: " + m["pause_reason"] + ")" if m["paused"] else "")
        if m.get("outcome"):
            text += f": {m['outcome']['result']} ({m['outcome']['cause']}): {m['outcome']['reason']}"
        return text + (f"; queued {r['queued']}" if r.get("queued") else "")
    ctl.emit(ctl.call("mission"), render)
    return EXIT_OK


def _jobs_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--limit", type=int, default=20, help="newest jobs to list")


@subcommand("jobs", "mission history from the journal (newest first)", _jobs_args)
def _jobs(args: argparse.Namespace, ctl: Ctl) -> int:
    def render(r: dict) -> str:
        if not r["jobs"]:
            return "no jobs yet"
        lines = []
        for j in r["jobs"]:
            c = j["command"]
            dest = c.get("destination", {})
            where = dest.get("name") or dest.get("id") or dest.get("kind")
            lines.append(f"{j['id']:>4}  {j['state']:<11} {c.get('object', '?')} -> {where}"
                         + (f"  ({j['cause']}: {j['reason']})" if j.get("reason") else ""))
        return "\n".join(lines)
    ctl.emit(ctl.call("jobs", {"limit": args.limit}), render)
    return EXIT_OK


@subcommand("resume", "go on with a paused mission (after `fetchctl reset` if an e-stop paused it)")
def _resume(args: argparse.Namespace, ctl: Ctl) -> int:
    ctl.emit(ctl.call("resume"), lambda r: "resumed" if r.get("mission") else "no mission to resume")
    return EXIT_OK
