#!/usr/bin/env python3
"""Whole fetch missions over seeded worlds: success end to end and per phase, sim time per phase, recoveries.

Each episode runs the whole daemon in-process on a ``random`` world
(``--seeds``, e.g. ``1-6``), in its own worker process, and gives it one fetch
through the socket: the ``--object`` (the banana by default) to a destination
that cycles with the seed — seed 1 home, 2 the tag-0 bin, 3 the astronaut (the
world's people are enrolled in the sim face set), 4 home again, and so on. It
is judged on the simulator's ground truth (:mod:`fetchd.sim_driver.delivery`):
success is the mission ending DONE *and* the object really at its destination
— on the floor near home, inside the bin's footprint, or in the hand-over
zone by the person — and released. Per-phase success is how many of the
episodes that entered a phase went on past it; per-phase times are sim seconds
from the job's journal; recoveries (vision fallbacks, re-searches,
re-grasps) are counted from the journal too. The realism knobs (``--knobs
on``: camera latency, misregistration, odometry drift) are bench/nav_worlds.py's.
Detection is the simulator's ground truth unless ``--model`` names a YOLO .onnx
file. The camera is 320×240 to keep the bench fast, except in the person
episodes (``--person-camera``, 640×480, the product's default): measured here,
the tiny renderer's 320×240 face is too coarse for dlib's locator at any
distance the head can frame it (at 1.0 m the face leaves the top of the frame),
while at 640×480 it is found 0–30° off its facing at 1.5 m. Each episode has a budget of ``--sim-timeout`` seconds of sim time, so a
loaded machine changes how long the bench takes, not its results.

    .venv/bin/python bench/mission.py [--seeds 1-6] [--nav mapped|vision] [--knobs off|on] [--jobs 2]
                                      [--object banana] [--model M] [--camera 320x240]
                                      [--person-camera 640x480]
                                      [--sim-timeout 2400] [--set section.key=value ...]

Peers on record (printed with the results): OK-Robot 58.5 % end to end in real
homes; HomeRobot's OVMM challenge baseline under 20 % in simulation; the
reference design reached end to end in simulation only.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from fetchd.testing.mission_episode import went_past  # noqa: E402
from nav_worlds import KNOBS, parse_seeds, parse_sets  # noqa: E402

#: the destination of seed s is DESTINATIONS[(s - 1) % 3]: (kind, the fetch method's ``to``)
DESTINATIONS = (("home", None), ("tag", "tag:0"), ("person", "person:astronaut"))
#: the phases of a fetch, in order (per-phase success and time are reported for each)
PHASES = ("SEARCH", "PLAN_GRASP", "PRE_GRASP", "GRASP", "VERIFY_GRASP", "RETURN", "DELIVER")
PEERS = ("OK-Robot: 58.5 % end to end in 10 real homes (pick and drop, open vocabulary)",
         "HomeRobot OVMM challenge baseline: under 20 % end to end in simulation",
         "the reference design: end to end in simulation only (mapped mode abandoned on the real robot)")
GOALS = {("mapped", "off"): 90.0, ("mapped", "on"): 80.0, ("vision", "off"): 50.0, ("vision", "on"): 50.0}
RESULT_TAG = "MISSION-EPISODE "


def destination(seed: int) -> tuple[str, str | None]:
    return DESTINATIONS[(seed - 1) % len(DESTINATIONS)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", nargs="+", default=["1-6"], help="world seeds: N, A-B, or several")
    ap.add_argument("--nav", nargs="+", default=["mapped"], choices=["mapped", "vision"], help="navigation mode(s)")
    ap.add_argument("--knobs", nargs="+", default=["off"], choices=["off", "on"], help="realism knobs off/on")
    ap.add_argument("--object", default="banana", help="the object to fetch (a class every random world has)")
    ap.add_argument("--model", default="", help="YOLO .onnx file (default: the sim's ground-truth detector)")
    ap.add_argument("--camera", default="320x240", help="camera resolution WxH")
    ap.add_argument("--person-camera", default="640x480",
                    help="camera resolution WxH of the episodes that deliver to a person")
    ap.add_argument("--jobs", type=int, default=1, help="episodes at once, each in its own worker process")
    ap.add_argument("--sim-timeout", type=float, default=2400.0, help="per episode, seconds of sim time")
    ap.add_argument("--wall-timeout", type=float, default=3600.0, help="per episode, seconds (a safety net)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="config override (TOML value), e.g. mission.max_researches=1")
    ap.add_argument("--json", metavar="PATH", help="also write every episode's record to PATH (with its trail: the "
                    "last navigation and manipulation notes, phases and recoveries, the true robot position at each)")
    ap.add_argument("--worker", metavar="TASK_JSON", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return _worker(json.loads(args.worker))
    cameras = {}
    for name, value in (("--camera", args.camera), ("--person-camera", args.person_camera)):
        try:
            cameras[name] = _resolution(value)
        except ValueError:
            ap.error(f"{name} {value!r}: expected WIDTHxHEIGHT of positive integers, e.g. 320x240")
    try:
        seeds = parse_seeds(args.seeds)
        extra = parse_sets(args.set)
    except ValueError as exc:
        ap.error(str(exc))
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: expected a positive number of worker processes")
    if args.model and not Path(args.model).is_file():
        ap.error(f"--model {args.model!r}: no such file")
    tasks = []
    for knobs in args.knobs:
        for nav in args.nav:
            for seed in seeds:
                kind, to = destination(seed)
                width, height = cameras["--person-camera" if kind == "person" else "--camera"]
                over = {"sim": dict(KNOBS) if knobs == "on" else {}, **{k: dict(v) for k, v in extra.items()}}
                if args.model:
                    over.setdefault("perception", {})["model"] = str(Path(args.model).resolve())
                tasks.append({"seed": seed, "nav": nav, "knobs": knobs, "kind": kind, "object": args.object,
                              "to": to, "width": width, "height": height, "extra": over,
                              "sim_timeout": args.sim_timeout, "wall_timeout": args.wall_timeout})
    print(f"detector: {args.model or 'sim ground truth'}; camera {args.camera} "
          f"({args.person_camera} to a person); {len(tasks)} episodes, "
          f"{args.jobs} at once; budget {args.sim_timeout:g} s of sim time each; fetch the {args.object}",
          flush=True)
    print(f"{'seed':>4} {'nav':6} {'knobs':5} {'to':6} {'ok':3} {'result':9} {'cause':14} {'ended in':12} "
          f"{'sim s':>7} {'wall s':>7}  recoveries | truth", flush=True)
    rows = []
    for task, rec in zip(tasks, _run_all(tasks, args.jobs)):
        rows.append((task, rec))
        print(_row(task, rec), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps([{"task": t, "episode": r} for t, r in rows], indent=1, default=str))
    _summary(rows, args)
    return 0


def _resolution(text: str) -> tuple[int, int]:
    """``"320x240"`` -> (320, 240); ValueError unless two positive integers."""
    width, height = (int(v) for v in text.lower().split("x"))
    if width <= 0 or height <= 0:
        raise ValueError(text)
    return width, height


# -- workers -------------------------------------------------------------------------------------
def _worker(task: dict) -> int:
    """One episode; prints its record as one tagged JSON line, then leaves at once (a daemon's
    native threads have no business in interpreter teardown; the record is all that counts)."""
    from fetchd.testing.mission_episode import rpc_start, run_mission, sim_overrides
    try:
        over = sim_overrides("random", task["seed"], task["width"], task["height"], task["nav"], task["extra"])
        ep = run_mission(rpc_start("fetch", {"object": task["object"], "to": task["to"]}), over,
                         wall_timeout=task["wall_timeout"], sim_timeout=task["sim_timeout"])
        rec = dataclasses.asdict(ep)
        rec.pop("events", None)
        rec["success"] = ep.success
    except Exception as exc:           # a refused fetch, a world that cannot be built: the bench goes on
        rec = {"error": f"{type(exc).__name__}: {exc}"}
    sys.stdout.write(RESULT_TAG + json.dumps(rec, default=str) + "\n")
    sys.stdout.flush()
    os._exit(0)


def _run_all(tasks: list[dict], jobs: int):
    """Each task in a fresh worker process (``--worker``), ``jobs`` at once; records in task order.
    A worker's output goes to a log file (kept when it left no record) and its record is the
    tagged line in it."""
    running: dict[int, tuple[subprocess.Popen, Path, object]] = {}
    done: dict[int, dict] = {}
    nxt, emit = 0, 0
    logdir = Path(os.environ.get("TMPDIR", "/tmp"))
    while emit < len(tasks):
        while nxt < len(tasks) and len(running) < jobs:
            log = logdir / f"fetchd-bench-mission-{os.getpid()}-{nxt}.log"
            out = open(log, "wb")
            proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(tasks[nxt])],
                                    stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            running[nxt] = (proc, log, out)
            nxt += 1
        for i, (proc, log, out) in list(running.items()):
            if proc.poll() is None:
                continue
            out.close()
            text = log.read_text(errors="replace")
            line = next((ln for ln in text.splitlines() if ln.startswith(RESULT_TAG)), None)
            done[i] = (json.loads(line[len(RESULT_TAG):]) if line else
                       {"error": f"worker exited {proc.returncode} without a record; log {log}"})
            if line and "error" not in done[i]:
                log.unlink(missing_ok=True)
            del running[i]
        while emit in done:
            yield done.pop(emit)
            emit += 1
        time.sleep(0.5)


# -- report --------------------------------------------------------------------------------------
def _row(task: dict, rec: dict) -> str:
    head = f"{task['seed']:4d} {task['nav']:6} {task['knobs']:5} {task['kind']:6}"
    if "error" in rec:
        return f"{head} {'no':3} {'error':9} {'-':14} {'-':12} {'-':>7} {'-':>7}  {rec['error'][:120]}"
    rec_s = ",".join(f"{k} {n}" for k, n in sorted(rec["recoveries"].items()) if k not in ("pause", "resume")) or "-"
    return (f"{head} {'yes' if rec['success'] else 'no':3} {rec['result']:9} {rec['cause']:14} {rec['phase']:12} "
            f"{rec['sim_time']:7.1f} {rec['wall_time']:7.1f}  {rec_s} | {rec['delivery']['verdict']}"
            + ("" if rec["success"] else f" | {rec['reason']}"))


def _summary(rows: list[tuple[dict, dict]], args) -> None:
    print("\nsummary (success = the mission DONE and, by ground truth, the object at its destination and released)")
    for knobs in args.knobs:
        for nav in args.nav:
            group = [(t, r) for t, r in rows if t["nav"] == nav and t["knobs"] == knobs]
            eps = [r for _, r in group if "error" not in r]
            wins = sum(1 for r in eps if r["success"])
            said_done = sum(1 for r in eps if r["result"] == "done")
            errors = len(group) - len(eps)
            goal = GOALS.get((nav, knobs))
            print(f"  {nav} knobs {knobs}: end to end {wins}/{len(group)} = {_pct(wins, len(group))}"
                  f" (goal {goal:g} %)" + f"; mission said DONE {said_done}, of which truth refused "
                  f"{said_done - wins}" + (f"; {errors} episodes errored" if errors else ""))
            for kind, _ in DESTINATIONS:
                sub = [r for t, r in group if t["kind"] == kind and "error" not in r]
                if sub:
                    print(f"      to {kind:6}: {sum(1 for r in sub if r['success'])}/{len(sub)}")
            print(f"      {'phase':13} {'passed':>9} {'share':>6} {'mean sim s':>10} {'max sim s':>9}")
            for phase in PHASES:
                entered = [r for r in eps if phase in r["phases"]]
                passed = [r for r in entered if went_past(r["phases"], phase)]
                times = [r["durations"].get(phase) for r in entered if phase in r["durations"]]
                print(f"      {phase:13} {len(passed):>4}/{len(entered):<4} {_pct(len(passed), len(entered)):>6} "
                      f"{_mean(times):10.1f} {max(times, default=math.nan):9.1f}")
            total = [r["sim_time"] for r in eps if r["success"]]
            print(f"      whole fetch on success: mean {_mean(total):.1f} s sim, "
                  f"{_mean([r['wall_time'] for r in eps if r['success']]):.1f} s wall")
            used = collections.Counter()
            for r in eps:
                used.update({k: n for k, n in r["recoveries"].items()})
            with_rec = sum(1 for r in eps if any(k not in ("pause", "resume") for k in r["recoveries"]))
            print(f"      recoveries used: {', '.join(f'{k} {n}' for k, n in used.most_common()) or 'none'} "
                  f"(in {with_rec} of {len(eps)} episodes; successes that needed one: "
                  f"{sum(1 for r in eps if r['success'] and r['recoveries'])})")
            causes = collections.Counter(f"{r['cause']} in {r['phase']}" for r in eps if not r["success"]
                                         and r["result"] != "done")
            if causes:
                print(f"      failures: {', '.join(f'{c} x{n}' for c, n in causes.most_common())}")
    print("\npeers on record:")
    for peer in PEERS:
        print(f"  {peer}")


def _pct(n: int, d: int) -> str:
    return f"{100.0 * n / d:.0f} %" if d else "-"


def _mean(xs) -> float:
    xs = [float(x) for x in xs if x is not None and math.isfinite(float(x))]
    return sum(xs) / len(xs) if xs else math.nan


if __name__ == "__main__":
    sys.exit(main())
