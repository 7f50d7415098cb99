#!/usr/bin/env python3
"""Seeded grasp trials in the simulator (issue 11): pick success, the verification against truth, plan and sim time.

Each trial is ``pick CLASS`` through the whole daemon in a ``grasp-trial``
world (``fetchd/sim_driver/world_spec.py:grasp_trial``: one 6 m room, the
object 0.5–1.5 m ahead within ±20° of the robot's heading, on the floor or on
a 0.25–0.35 m table, in half the seeds with one or two things 1–10 cm from
it; bottles on the floor only), for every class in ``--classes`` and seed
0..N-1, with the simulator's ground-truth detector (``gt``: the figures then
measure grasping, not recall) and/or YOLO (``yolo``, ``--model``). It is
judged on the simulator's ground truth, which the robot never reads
(``fetchd/testing/grasp_episode.py``): success is the object still between
both fingers and nothing else after a 3 s carry, and at least 5 cm above
where it started.

Why a fresh process per trial: each episode builds and tears down a whole
daemon and pybullet world, and a crash (a known native heap-corruption abort
at interpreter exit is under investigation) must lose that one trial, not
the run. A worker prints its result before it exits, so an abort at exit
keeps the result and is counted apart; a worker that dies or hangs first is
recorded as an error. Why JSON lines: every trial is appended to ``--json``
as it finishes, so a long run interrupted (Ctrl-C, a reboot) continues with
``--resume``, which skips the trials already in the file (``--retry-errors``
runs the errors again); rows made with a different setup (camera, budgets,
model, ``--set``) are not reused.

Figures, per detector: success per class, on the first try (one attempt) and
after re-grasps, isolated and cluttered apart; the verification's confusion
matrix against truth over the trials where a grasp was verified (the goal: no
trial reported held that is not held); planning time p50/p99 over every plan
made; sim time per grasp; failures by cause, with their reasons. The issue's
goals are printed beside them, and the peers on record (not re-run here:
other robots, other homes).

    .venv/bin/python bench/grasp.py [--trials 50] [--classes banana bottle cup "sports ball"]
                                    [--detector gt|yolo|both] [--model M] [--json out.jsonl [--resume]]
                                    [--jobs 1] [--camera 640x480] [--set SECTION.KEY=VALUE ...]
    smoke run: .venv/bin/python bench/grasp.py --trials 2 --classes banana --detector gt
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CLASSES = ("banana", "bottle", "cup", "sports ball")
DEFAULT_MODEL = "/work/shared/models/yolov8n_coco_int8.onnx"
RESULT_MARK = "GRASP-TRIAL-RESULT "
#: the issue's goals
GOAL_ISOLATED, GOAL_CLUTTER, GOAL_YOLO_GAP, GOAL_PLAN_P99_MS = 0.95, 0.85, 0.05, 50.0
PEERS = ("OK-Robot (real homes): 58.5 % pick-and-drop overall, 82 % uncluttered",
         "HomeRobot heuristic grasp: about 20 % end to end",
         "the reference robot: no grasp verification (every 'held' unchecked)")


# --- the worker: one trial in this fresh process ------------------------------------------

def worker(job: dict) -> int:
    """Run one trial and print its row after :data:`RESULT_MARK` (before the interpreter exits)."""
    from fetchd.sim_driver.trial_world import grasp_trial
    from fetchd.testing.grasp_episode import run_grasp_episode

    cls, seed = job["cls"], job["seed"]
    spec = grasp_trial(seed, cls)           # the same world the sim builds from these settings
    over = {sec: dict(keys) for sec, keys in job["overrides"].items()}
    over.setdefault("sim", {}).update({"world": "grasp-trial", "seed": seed, "trial_class": cls})
    over.setdefault("perception", {})["model"] = job["model"] if job["detector"] == "yolo" else ""
    ep = run_grasp_episode(cls, "pick", overrides=over, wall_timeout=job["wall_timeout"],
                           sim_timeout=job["sim_timeout"])
    final = next((e for e in reversed(ep.events) if "result" in e), {})
    attempts = [{"result": a.get("result"), "reason": a.get("reason", ""), "planned": bool(a.get("plan")),
                 "verdict": (a.get("verdict") or {}).get("result")} for a in final.get("attempts", [])]
    row = {"result": ep.result, "cause": ep.cause, "reason": ep.reason, "attempts": ep.attempts,
           "attempt_log": attempts, "verified": any(a["verdict"] for a in attempts),
           "truth_held": ep.truth_held, "rise": ep.rise, "success": ep.success,
           "sim_time": ep.sim_time, "wall_time": ep.wall_time, "plan_ms": ep.plan_ms, "picture": ep.picture,
           "surface": spec.notes["surface"], "clutter": spec.notes["clutter"],
           "clutter_gaps": spec.notes["clutter_gaps"], "distance": spec.notes["distance"],
           "bearing_deg": math.degrees(spec.notes["bearing"])}
    print(RESULT_MARK + json.dumps(row, default=_nan_safe), flush=True)
    return 0


def _nan_safe(v):
    return None if isinstance(v, float) and not math.isfinite(v) else str(v)


# --- the runner -------------------------------------------------------------------------------

def _key(row: dict) -> tuple:
    return row["detector"], row["cls"], row["seed"]


def run_trial(job: dict, procs: dict, lock: threading.Lock) -> dict:
    """One trial in a fresh ``python bench/grasp.py --worker`` process; always returns a row."""
    t0 = time.monotonic()
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(job)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, cwd=str(ROOT))
    with lock:
        procs[proc.pid] = proc
    hung = False
    try:
        out, err = proc.communicate(timeout=job["wall_timeout"] + 180)
    except subprocess.TimeoutExpired:
        hung = True
        _kill(proc)
        out, err = proc.communicate()
    finally:
        with lock:
            procs.pop(proc.pid, None)
    row = {k: job[k] for k in ("detector", "cls", "seed")}
    row.update(setup=job["setup"], exit_code=proc.returncode, process_s=time.monotonic() - t0)
    found = [line for line in out.splitlines() if line.startswith(RESULT_MARK)]
    if found:
        row.update(json.loads(found[-1][len(RESULT_MARK):]), status="ok")
        if proc.returncode != 0:         # the result is in; the process died on its way out
            row["exit_note"] = _exit_text(proc.returncode) + " after the result"
            row["exit_stderr"] = _tail(err)     # for whoever investigates the abort at exit
    else:
        why = "hung (killed)" if hung else _exit_text(proc.returncode)
        row.update(status="error", result="error", cause="error", reason=f"worker {why}: {_tail(err)}",
                   success=False, truth_held=False, attempts=0, verified=False, plan_ms=[])
    return row


def _kill(proc: subprocess.Popen) -> None:
    """Kill the worker we started and its process group (its session: start_new_session)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _exit_text(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


def _tail(err: str, n: int = 400) -> str:
    """The worker's last words: a traceback's exception line, else its last stderr line."""
    lines = [ln.strip() for ln in (err or "").splitlines() if ln.strip()]
    if not lines:
        return "(no stderr)"
    unindented = [ln for ln in (err or "").splitlines() if ln.strip() and not ln[0].isspace()]
    return (unindented[-1] if unindented else lines[-1])[:n]


def load_rows(path: Path, setups: dict) -> tuple[dict, int]:
    """Rows already in ``path`` made with this run's setup for their detector (``setups[detector]``;
    the last row of a trial wins), and how many rows were made otherwise."""
    rows, other = {}, 0
    with path.open() as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:     # a line cut short by a kill mid-write
                continue
            if row.get("setup") != setups.get(row.get("detector")):
                other += 1
                continue
            rows[_key(row)] = row
    return rows, other


# --- the report ------------------------------------------------------------------------------

def _pct(values, q):
    xs = sorted(v for v in values if v is not None and math.isfinite(v))
    if not xs:
        return float("nan")
    k = (len(xs) - 1) * q / 100
    lo = math.floor(k)
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def _mean(values):
    xs = [v for v in values if v is not None and math.isfinite(v)]
    return sum(xs) / len(xs) if xs else float("nan")


def _rate(rows, pred=lambda r: r["success"]) -> str:
    if not rows:
        return "    -    "
    k = sum(1 for r in rows if pred(r))
    return f"{k:3d}/{len(rows):<3d}{100 * k / len(rows):4.0f}%"


def _frac(rows) -> float:
    return sum(r["success"] for r in rows) / len(rows) if rows else float("nan")


def _cause(row: dict) -> str:
    if row["status"] == "error":
        return "error (worker)"
    if row["result"] == "held":
        if not row["truth_held"]:
            return "reported held, NOT held by truth"
        return "held by truth, but risen < 5 cm"
    return row["cause"] or row["result"]


def _last_reason(row: dict) -> str:
    """The reason of the attempt that ended the trial (a trial's own reason strings every attempt together)."""
    log = row.get("attempt_log") or []
    text = log[-1]["reason"] if log else row.get("reason", "")
    if row["status"] == "ok" and row["result"] == "held" and row["truth_held"]:
        text = f"rose {100 * row['rise']:+.1f} cm ({row['surface']}); {text}"
    return text


def report(rows: list[dict], detectors: list[str], classes: list[str]) -> None:
    rates = {}
    for det in detectors:
        mine = [r for r in rows if r["detector"] == det]
        if not mine:
            continue
        name = "sim ground truth" if det == "gt" else "YOLO"
        print(f"\n== detector {det} ({name}): {len(mine)} trials ==")
        print(f"  {'class':12s} {'success':>12s} {'first try':>12s} {'isolated':>12s} {'clutter':>12s} "
              f"{'floor':>12s} {'table':>12s} {'truth held':>12s} {'errors':>6s}")
        groups = [(c, [r for r in mine if r["cls"] == c]) for c in classes] + [("all", mine)]
        for cls, rs in groups:
            if not rs:
                continue
            iso = [r for r in rs if not r.get("clutter")]
            clu = [r for r in rs if r.get("clutter")]
            print(f"  {cls:12s} {_rate(rs):>12s} {_rate(rs, lambda r: r['success'] and r['attempts'] == 1):>12s} "
                  f"{_rate(iso):>12s} {_rate(clu):>12s} "
                  f"{_rate([r for r in rs if r.get('surface') == 'floor']):>12s} "
                  f"{_rate([r for r in rs if r.get('surface') == 'table']):>12s} "
                  f"{_rate(rs, lambda r: r['truth_held']):>12s} "
                  f"{sum(r['status'] == 'error' for r in rs):6d}")
        print("  (success: held by truth after the carry and risen >= 5 cm; truth held: the first half only)")
        iso_all = [r for r in mine if not r.get("clutter")]
        clu_all = [r for r in mine if r.get("clutter")]
        rates[det] = _frac(mine)
        if det == "gt":
            print(f"  goal (GT): isolated >= {100 * GOAL_ISOLATED:.0f} % -> {_verdict(_frac(iso_all), GOAL_ISOLATED)}; "
                  f"clutter >= {100 * GOAL_CLUTTER:.0f} % -> {_verdict(_frac(clu_all), GOAL_CLUTTER)}")
        verified = [r for r in mine if r["status"] == "ok" and r.get("verified")]
        said = lambda r: r["result"] == "held"        # noqa: E731
        tp = sum(1 for r in verified if said(r) and r["truth_held"])
        fp = sum(1 for r in verified if said(r) and not r["truth_held"])
        fn = sum(1 for r in verified if not said(r) and r["truth_held"])
        tn = sum(1 for r in verified if not said(r) and not r["truth_held"])
        print(f"  verification vs truth ({len(verified)} trials where a grasp was verified):")
        print(f"    {'':22s} {'truly held':>11s} {'not held':>9s}")
        print(f"    {'reported held':22s} {tp:11d} {fp:9d}   <- false 'held': goal 0 -> "
              f"{('met' if fp == 0 else 'NOT met') if verified else 'no verified trials'}")
        print(f"    {'reported not held':22s} {fn:11d} {tn:9d}")
        plans = [ms for r in mine for ms in r.get("plan_ms") or []]
        p99 = _pct(plans, 99)
        print(f"  planning: {len(plans)} plans, p50 {_pct(plans, 50):.1f} ms, p99 {p99:.1f} ms, max "
              f"{_pct(plans, 100):.1f} ms; goal p99 < {GOAL_PLAN_P99_MS:.0f} ms -> "
              f"{'met' if p99 < GOAL_PLAN_P99_MS else ('NOT met' if plans else 'no plans')}")
        done = [r for r in mine if r["status"] == "ok"]
        wins = [r for r in done if r["success"]]
        print(f"  sim time per grasp: all {len(done)}: mean {_mean([r['sim_time'] for r in done]):.1f} s, "
              f"p50 {_pct([r['sim_time'] for r in done], 50):.1f} s; successes {len(wins)}: mean "
              f"{_mean([r['sim_time'] for r in wins]):.1f} s, p50 {_pct([r['sim_time'] for r in wins], 50):.1f} s")
        walls = [r.get("process_s") for r in mine]
        print(f"  wall time per trial (whole process): mean {_mean(walls):.1f} s, p50 {_pct(walls, 50):.1f} s, "
              f"max {_pct(walls, 100):.1f} s; episode alone mean {_mean([r.get('wall_time') for r in done]):.1f} s")
        exits = [r for r in mine if r.get("exit_note")]
        if exits:
            print(f"  workers that died after their result (kept): {len(exits)} "
                  f"({', '.join(sorted({r['exit_note'] for r in exits}))})")
        failures = collections.defaultdict(list)
        for r in mine:
            if not r["success"]:
                failures[_cause(r)].append(r)
        if failures:
            print("  failures by cause:")
            for cause, rs in sorted(failures.items(), key=lambda kv: -len(kv[1])):
                trials = ", ".join(f"{r['cls']}/{r['seed']}" for r in rs[:8]) + (" ..." if len(rs) > 8 else "")
                print(f"    {len(rs):3d}  {cause}  [{trials}]")
                for reason in list(dict.fromkeys(_last_reason(r) for r in rs))[:3]:
                    print(f"           e.g. {reason[:150]}")
        firsts = collections.Counter((r.get("attempt_log") or [{"result": r["result"]}])[0]["result"]
                                     for r in mine)
        print("  first attempts ended: " + ", ".join(f"{k} {v}" for k, v in firsts.most_common()))
    if "gt" in rates and "yolo" in rates:
        diff = rates["gt"] - rates["yolo"]
        print(f"\n  goal: YOLO within {100 * GOAL_YOLO_GAP:.0f} points of GT -> "
              f"{'met' if diff <= GOAL_YOLO_GAP + 1e-9 else 'NOT met'} (GT {100 * rates['gt']:.0f} %, "
              f"YOLO {100 * rates['yolo']:.0f} %)")
    print("\npeers on record (not re-run here):")
    for peer in PEERS:
        print(f"  {peer}")


def _verdict(value: float, goal: float) -> str:
    if not math.isfinite(value):
        return "no trials"
    return f"{'met' if value >= goal else 'NOT met'} ({100 * value:.0f} %)"


def _print_row(row: dict) -> None:
    clutter = f"{len(row.get('clutter') or [])}" if row["status"] == "ok" else "?"
    rise = f"{100 * row['rise']:6.1f}" if row["status"] == "ok" else "     -"
    sim_t = row.get("sim_time")
    print(f"{row['detector']:4s} {row['cls']:11s} {row['seed']:4d} {row.get('surface', '?'):5s} {clutter:>3s} "
          f"{row['result']:8s} {(row.get('cause') or '-'):16s} {row['attempts']:3d} "
          f"{('OK' if row['success'] else '-'):4s} "
          f"{('yes' if row['truth_held'] else 'no'):5s} {rise} "
          f"{(sim_t if isinstance(sim_t, (int, float)) else float('nan')):6.1f} {row['process_s']:6.1f}  "
          f"{(row.get('reason') or '')[:90]}", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--trials", type=int, default=50, help="seeds 0..N-1 per class and detector")
    ap.add_argument("--classes", nargs="+", default=list(CLASSES), metavar="CLASS")
    ap.add_argument("--detector", choices=("gt", "yolo", "both"), default="both")
    ap.add_argument("--model", default=DEFAULT_MODEL, help="YOLO .onnx file for --detector yolo")
    ap.add_argument("--json", type=Path, help="append one JSON line per trial here as it finishes")
    ap.add_argument("--resume", action="store_true", help="skip the trials already in --json")
    ap.add_argument("--retry-errors", action="store_true", help="with --resume: run the errored trials again")
    ap.add_argument("--jobs", type=int, default=1, help="trials run at once, each in its own process")
    ap.add_argument("--camera", default="640x480", help="camera resolution WxH (default: the robot's)")
    ap.add_argument("--sim-timeout", type=float, default=400.0, help="per trial, seconds of sim time")
    ap.add_argument("--wall-timeout", type=float, default=900.0, help="per trial, seconds (a safety net)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="a config override for every trial (repeatable)")
    args = ap.parse_args(argv)
    if args.worker:
        return worker(json.loads(args.worker))

    from fetchd.sim_driver.world_spec import TARGET_CLASSES
    bad = [c for c in args.classes if c not in TARGET_CLASSES]
    if bad:
        ap.error(f"--classes {bad}: must be among {', '.join(TARGET_CLASSES)}")
    detectors = ["gt", "yolo"] if args.detector == "both" else [args.detector]
    if "yolo" in detectors and not Path(args.model).is_file():
        ap.error(f"--model {args.model}: no such file (YOLO trials need it; or --detector gt)")
    try:
        width, height = (int(v) for v in args.camera.lower().split("x"))
        overrides: dict = {"sim": {"camera_width": width, "camera_height": height}}
        from fetchd.config import parse_override     # the one --set parser
        for text in args.set:
            for section, values in parse_override(text).items():
                overrides.setdefault(section, {}).update(values)
    except ValueError as exc:
        ap.error(str(exc))
    if args.resume and not args.json:
        ap.error("--resume needs --json (the file to continue)")
    if args.json and args.json.exists() and args.json.stat().st_size and not args.resume:
        ap.error(f"--json {args.json} exists: pass --resume to continue it, or delete it")
    # what makes two rows comparable (the model only matters to YOLO rows)
    setups = {det: {"camera": [width, height], "overrides": overrides, "sim_timeout": args.sim_timeout,
                    "wall_timeout": args.wall_timeout, "model": Path(args.model).name if det == "yolo" else None}
              for det in ("gt", "yolo")}
    jobs = [{"detector": det, "cls": cls, "seed": seed, "model": str(args.model), "overrides": overrides,
             "sim_timeout": args.sim_timeout, "wall_timeout": args.wall_timeout, "setup": setups[det]}
            for det in detectors for cls in args.classes for seed in range(args.trials)]
    done: dict = {}
    if args.resume and args.json.exists():
        done, other = load_rows(args.json, setups)
        if other:
            print(f"resume: {other} rows in {args.json} were made with another setup; not reused", flush=True)
        if args.retry_errors:
            done = {k: r for k, r in done.items() if r["status"] != "error"}
    todo = [j for j in jobs if _key(j) not in done]
    rows = [done[_key(j)] for j in jobs if _key(j) in done]
    print(f"grasp trials: {len(jobs)} ({', '.join(detectors)} x {', '.join(args.classes)} x seeds "
          f"0..{args.trials - 1}); "
          f"{len(rows)} already in {args.json}, {len(todo)} to run, {args.jobs} at a time; camera {width}x{height}"
          + (f"; YOLO model {args.model}" if "yolo" in detectors else ""), flush=True)
    print(f"{'det':4s} {'class':11s} {'seed':>4s} {'surf':5s} {'clu':>3s} {'result':8s} {'cause':16s} {'att':>3s} "
          f"{'succ':4s} {'truth':5s} {'rise cm':>6s} {'sim s':>6s} {'wall s':>6s}  reason", flush=True)
    # result and cause: what the robot reported; succ, truth and rise: the simulator's ground truth
    procs: dict = {}
    lock = threading.Lock()
    out = args.json.open("a") if args.json else None
    pool = ThreadPoolExecutor(max_workers=max(1, args.jobs))
    futures: list = []
    try:
        futures = [pool.submit(run_trial, j, procs, lock) for j in todo]
        for fut in as_completed(futures):
            row = fut.result()
            rows.append(row)
            if out:
                out.write(json.dumps(row, default=_nan_safe) + "\n")
                out.flush()
            _print_row(row)
    except KeyboardInterrupt:
        print("\ninterrupted: killing the running trials (they are not recorded; --resume continues)", flush=True)
        for f in futures:
            f.cancel()
        with lock:
            for proc in list(procs.values()):
                _kill(proc)
        pool.shutdown(wait=True, cancel_futures=True)
        return 130
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
        if out:
            out.close()
    order = {_key(j): i for i, j in enumerate(jobs)}
    rows.sort(key=lambda r: order[_key(r)])
    report(rows, detectors, args.classes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
