#!/usr/bin/env python3
"""Search-and-approach over seeded worlds: success rate, sim time and distance, by mode and knobs.

Each episode runs the whole daemon in-process on a `random` world (``--seeds``,
e.g. ``1-20`` or ``3 7 21-25``), asks it to approach the world's first object
class (in name order), judges the result on the simulator's ground truth
(reached = within the 35 cm standoff, or, for an object on a table whose edge keeps
the base further off, stopped where the arm can pick it after a turn in place), then sends the robot ``home`` and judges
that on truth too (within 0.3 m of where it started). Every episode reports the
localisation's absolute trajectory error against truth (RMSE and max), with the
odometry-only error beside it and the odometry calibration learnt (distance scale /
heading drift in degrees per metre; the drift knobs' truth is 0.971 / -1.9), the keyframes it
held as wheel slips (the base wedged, its wheels turning), and a failed search the unknown floor it left
inside the mapped hull. Mapped and vision mode are each other's peer in the same run; the
realism knobs (camera latency, misregistration, odometry drift) run as a
second condition. Detection is the simulator's ground truth unless ``--model``
names a YOLO .onnx file, so the figures measure navigation, not recall. Each
episode has a budget of ``--sim-timeout`` seconds of *sim* time, so a loaded
machine changes how long the bench takes, not its results; the camera renders at
``--camera`` (320x240 by default: 2.5x faster than 640x480 with the tiny
renderer, and the map casts the same number of rays either way). ``--jobs N`` runs N
episodes at once, each in a fresh worker process; results print in seed order
and do not depend on the worker (only thread timing differs from a serial run).
A failure prints the navigator's last ``--notes`` progress notes with their sim
time, and the map picture's path.

    .venv/bin/python bench/nav_worlds.py [--seeds 1-20] [--modes mapped vision] [--knobs off on]
                                         [--sim-timeout 600] [--camera 320x240] [--model M]
                                         [--no-home] [--set section.key=value ...] [--jobs N] [--notes K]
"""

from __future__ import annotations

import argparse
import collections
import math
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fetchd.testing.episode import run_episode  # noqa: E402

KNOBS = {"camera_latency_ms": 150.0, "misregistration_px": 4, "odom_scale_error": 0.03,
         "odom_heading_drift_deg_per_m": 2.0}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", nargs="+", default=["1-10"], help="world seeds: N, A-B, or several")
    ap.add_argument("--worlds", type=int, default=None, help="shorthand for --seeds 1-N")
    ap.add_argument("--no-home", action="store_true", help="skip the return home after a success")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="config override (TOML value), e.g. localisation.enabled=false")
    ap.add_argument("--modes", nargs="+", default=["mapped", "vision"], choices=["mapped", "vision"])
    ap.add_argument("--knobs", nargs="+", default=["off", "on"], choices=["off", "on"])
    ap.add_argument("--sim-timeout", type=float, default=600.0, help="per episode, seconds of sim time")
    ap.add_argument("--wall-timeout", type=float, default=1800.0, help="per episode, seconds (a safety net)")
    ap.add_argument("--camera", default="320x240", help="camera resolution WxH")
    ap.add_argument("--notes", type=int, default=6,
                    help="after a failure, print the navigator's last this many progress notes")
    ap.add_argument("--jobs", type=int, default=1,
                    help="episodes run at once, each in its own worker process (results print in order)")
    ap.add_argument("--model", default="", help="YOLO .onnx file (default: the sim's ground-truth detector)")
    args = ap.parse_args()
    try:
        width, height = (int(v) for v in args.camera.lower().split("x"))
    except ValueError:
        ap.error(f"--camera {args.camera!r}: expected WIDTHxHEIGHT, e.g. 320x240")
    try:
        seeds = parse_seeds(["1-" + str(args.worlds)] if args.worlds else args.seeds)
        extra = parse_sets(args.set)
    except ValueError as exc:
        ap.error(str(exc))
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: expected a positive number of worker processes")
    print(f"detector: {args.model or 'sim ground truth'}; camera {width}x{height}; budget "
          f"{args.sim_timeout:g} s of sim time per episode", flush=True)
    tasks = []
    for knobs in args.knobs:
        for mode in args.modes:
            for seed in seeds:
                over = {"sim": {"world": "random", "seed": seed, "camera_width": width, "camera_height": height,
                                **(KNOBS if knobs == "on" else {})}}
                for sec, table in extra.items():
                    over.setdefault(sec, {}).update(table)
                # the re-centring thresholds are pixels: keep their angles at this resolution
                over.setdefault("navigation", {}).update(
                    {"drift_stop_px": round(60 * width / 640), "drift_resume_px": round(40 * width / 640)})
                if args.model:
                    over["perception"] = {"model": args.model}
                tasks.append((seed, mode, knobs, over))
    print(f"{'seed':>4} {'mode':7} {'knobs':5} {'target':10} {'result':8} {'cause':11} {'truth m':>7} "
          f"{'sim s':>7} {'wall s':>7} {'driven m':>8} {'ATE m':>11} {'odom m':>11} {'home m':>7} "
          f"{'unk m2':>6} {'loc ms':>9} {'calib':>11} {'slips':>5}  reason", flush=True)
    rows = []
    for (seed, mode, knobs, _), ep in zip(tasks, _episodes(tasks, args)):
        ok = ep.result == "reached" and (ep.truth_distance <= 0.35 + 1e-9 or ep.arm_reach)
        home_ok = ok and (args.no_home or (ep.home == "reached" and ep.home_truth_distance <= 0.3))
        rows.append((mode, knobs, ok, home_ok, ep))
        status = ("ok" if home_ok else "ok-nohome") if ok else ep.result
        loc = ep.localisation or {}
        print(f"{seed:4d} {mode:7} {knobs:5} {ep.target:10} {status:8} "
              f"{ep.cause or '-':11} {ep.truth_distance:7.2f} {ep.sim_time:7.1f} {ep.wall_time:7.1f} "
              f"{ep.driven:8.2f} {ep.ate_rmse:5.2f}/{ep.ate_max:5.2f} {ep.odom_rmse:5.2f}/{ep.odom_max:5.2f} "
              f"{ep.home_truth_distance:7.2f} {(ep.unknown_m2 if not ok else float('nan')):6.1f} "
              f"{_kf_ms(loc, 'p50'):4.1f}/{_kf_ms(loc, 'p95'):4.1f} {_calibration(loc):>11} {loc.get('slips', 0):5d}  "
              f"{ep.reason[:60]}{'' if not ok or home_ok else ' | home: ' + str(ep.home)}"
              f"{'  map ' + ep.map if ep.map and not home_ok else ''}", flush=True)
        if not home_ok and args.notes:
            for t, job, note in ep.notes[-args.notes:]:
                print(f"{'':6}{t:7.1f} s {job}: {note[:140]}", flush=True)
    print("\nsummary (success = reached within 0.35 m by ground truth, or stopped where the arm can pick the "
          "object by truth (a table's edge keeps the base further off), then home within 0.3 m by truth)")
    for knobs in args.knobs:
        for mode in args.modes:
            eps = [(ok, ep) for m, k, ok, _, ep in rows if m == mode and k == knobs]
            homed = sum(1 for m, k, _, h, _ in rows if m == mode and k == knobs and h)
            wins = [ep for ok, ep in eps if ok]
            def mean(xs):
                xs = [x for x in xs if math.isfinite(x)]
                return statistics.mean(xs) if xs else float("nan")
            causes = collections.Counter(ep.cause or "short of the standoff" for ok, ep in eps if not ok)
            ates = [ep.ate_rmse for _, ep in eps if math.isfinite(ep.ate_rmse)]
            odos = [ep.odom_rmse for _, ep in eps if math.isfinite(ep.odom_rmse)]
            kf = [_kf_ms(ep.localisation, "p50") for _, ep in eps if ep.localisation]
            kf95 = [_kf_ms(ep.localisation, "p95") for _, ep in eps if ep.localisation]
            unk = [ep.unknown_m2 for ok, ep in eps if not ok and math.isfinite(ep.unknown_m2)]
            print(f"  {mode:7} knobs {knobs:3}: {homed}/{len(eps)} reached and home; ATE RMSE mean "
                  f"{mean(ates):.3f} m (odometry alone {mean(odos):.3f} m); localisation p50/p95 "
                  f"{mean(kf):.1f}/{mean(kf95):.1f} ms/keyframe; failed searches left {mean(unk):.1f} m2 unknown")
            print(f"  {mode:7} knobs {knobs:3}: {len(wins)}/{len(eps)} reached; on success mean sim "
                  f"{mean([e.sim_time for e in wins]):.1f} s, driven {mean([e.driven for e in wins]):.1f} m"
                  + (f"; failures: {', '.join(f'{c} {n}' for c, n in causes.most_common())}" if causes else ""))
    return 0


def _kf_ms(loc: dict | None, which: str) -> float:
    """The localisation's time per keyframe (``p50``, ``p95``, ...) from its status, or NaN."""
    return float(((loc or {}).get("ms_per_keyframe") or {}).get(which, math.nan))


def _calibration(loc: dict | None) -> str:
    """The odometry calibration learnt by the end, as distance scale / heading drift (deg per m)."""
    cal = (loc or {}).get("calibration") or {}
    if not cal.get("enabled"):
        return "-"
    return f"{cal['scale']:.3f}/{cal['drift_deg_per_m']:+.1f}"


def _one(task, args):
    """One episode (in a worker process with ``--jobs`` > 1)."""
    _, mode, _, over = task
    return run_episode(None, mode, over, wall_timeout=args.wall_timeout, sim_timeout=args.sim_timeout,
                       return_home=not args.no_home)


def _episodes(tasks, args):
    """The tasks' episodes, in task order. With ``--jobs N`` each runs in a fresh worker process
    (one episode per process: a pybullet world and a daemon's threads are not reused), N at once;
    an episode's result does not depend on which worker ran it, only on its seed and config."""
    if args.jobs == 1:
        for task in tasks:
            yield _one(task, args)
        return
    import concurrent.futures
    import multiprocessing
    with concurrent.futures.ProcessPoolExecutor(
            max_workers=args.jobs, mp_context=multiprocessing.get_context("spawn"),
            max_tasks_per_child=1) as pool:
        futures = [pool.submit(_one, task, args) for task in tasks]
        for future in futures:
            yield future.result()


def parse_seeds(items: list[str]) -> list[int]:
    """``["1-5", "9"]`` -> [1, 2, 3, 4, 5, 9]; a bad item is a ValueError saying what is allowed."""
    seeds: list[int] = []
    for item in items:
        for part in item.split(","):
            lo, sep, hi = part.partition("-")
            try:
                a, b = int(lo), int(hi) if sep else int(lo)
            except ValueError:
                raise ValueError(f"--seeds {part!r}: expected N or A-B (non-negative integers)") from None
            if a < 0 or b < a:
                raise ValueError(f"--seeds {part!r}: expected N or A-B with 0 <= A <= B")
            seeds.extend(range(a, b + 1))
    return list(dict.fromkeys(seeds))


def parse_sets(items: list[str]) -> dict[str, dict]:
    """``["localisation.enabled=false"]`` -> {"localisation": {"enabled": False}}: each item through
    :func:`fetchd.config.parse_override`, the one ``--set`` parser."""
    from fetchd.config import parse_override
    out: dict[str, dict] = {}
    for item in items:
        for section, table in parse_override(item).items():
            out.setdefault(section, {}).update(table)
    return out


if __name__ == "__main__":
    sys.exit(main())
