#!/usr/bin/env python3
"""Localisation on the simulator's own scans, replayed: fetchd's localiser vs the one before its match
ambiguity, odometry calibration and heading floor, on identical input.

Why a replay: a live episode is not repeatable (thread timing changes the path,
and the localiser's output changes where the robot drives), so one episode per
configuration compares two different drives. Here each seeded ``random`` world
is driven once (``--record``: search for the first object class, then home, as
``bench/nav_worlds.py`` does, knobs off and/or on) while every frame's odometry
at capture, capture stamp, true pose and, at each keyframe, the virtual laser
scan the navigator handed the localiser are logged to ``DIR/seedN-knobs.npz``.
Keyframes are chosen from odometry alone, so every configuration sees the same
keyframes with the same scans; only what it makes of them differs. The replay
is open loop: the drive is the recording's.

Figures per episode and configuration: the corrected pose's absolute
trajectory error against truth, RMSE over every frame, aligned at the start
(what ``bench/nav_worlds.py`` reports) and best-fit aligned (Horn/Umeyama, as
the TUM RGB-D benchmark does: a map rotated as a whole about the start counts
there, not here); odometry alone beside it; the calibration learnt (distance
scale / heading drift, deg/m; the drift knobs' truth is 0.971 / -1.94); and
CPU ms per keyframe; keyframes held as wheel slips. The peer is the localiser
as it was before those (``ambiguity_margin = 0``, ``calibrate_odometry =
false``, ``match_sigma_theta_deg = 0.5``, ``slip_overlap = 0``), in the same
process on the same recordings.

    .venv/bin/python bench/localisation_sim.py --record --seeds 1-6 [--knobs off on] [--dir D] [--jobs 2]
    .venv/bin/python bench/localisation_sim.py [--dir D] [--set localisation.KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import glob
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from nav_worlds import KNOBS, parse_seeds, parse_sets  # noqa: E402

DEFAULT_DIR = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "fetchd" / "scan-logs"
#: the localiser as it was before the match ambiguity, the odometry calibration and the 1-degree heading floor
PEER = {"ambiguity_margin": 0.0, "calibrate_odometry": False, "match_sigma_theta_deg": 0.5, "slip_overlap": 0.0}


# -- recording ---------------------------------------------------------------------------
def record(seed: int, knobs: str, out: Path, sim_timeout: float) -> str:
    """Drive one seeded world (search, then home) and log what the localiser was given."""
    from fetchd.navigation import localising
    from fetchd.testing import episode

    log = {"stamp": [], "now": [], "odom": [], "truth": [], "kf": [], "points": []}
    daemons = []
    make = episode.sim_daemon

    def sim_daemon(*a, **k):
        daemons.append(make(*a, **k))
        return daemons[-1]

    original = localising.NavLocalisation.localise

    def localise(self, frame, odom):
        truth = daemons[-1].drivers.providers["sim"].truth
        out_ = original(self, frame, odom)
        log["stamp"].append(frame.stamp)
        log["now"].append(truth.sim.clock.now())
        log["odom"].append((odom.x, odom.y, odom.theta))
        log["truth"].append(truth.robot_pose())
        kfs = self.localiser.keyframes if self.localiser else []
        if kfs and kfs[-1].stamp == frame.stamp and (not log["kf"] or log["kf"][-1][1] != kfs[-1].id):
            log["kf"].append((len(log["stamp"]) - 1, kfs[-1].id))
            log["points"].append(np.asarray(kfs[-1].points, np.float32))
        return out_

    episode.sim_daemon = sim_daemon
    localising.NavLocalisation.localise = localise
    over = {"sim": {"world": "random", "seed": seed, "camera_width": 320, "camera_height": 240,
                    **(KNOBS if knobs == "on" else {})},
            "navigation": {"drift_stop_px": 30, "drift_resume_px": 20}}
    ep = episode.run_episode(None, "mapped", over, wall_timeout=1800.0, sim_timeout=sim_timeout, return_home=True)
    sizes = [len(p) for p in log["points"]]
    np.savez_compressed(out, stamp=np.array(log["stamp"]), now=np.array(log["now"]),
                        odom=np.array(log["odom"]), truth=np.array(log["truth"]),
                        kf_frame=np.array([f for f, _ in log["kf"]], np.int64),
                        points=np.concatenate(log["points"]) if sizes else np.zeros((0, 2), np.float32),
                        sizes=np.array(sizes, np.int64), knobs=knobs, seed=seed)
    return (f"seed {seed} knobs {knobs}: {ep.result} ({ep.reason[:50]}), home {ep.home}, {len(sizes)} keyframes, "
            f"live ATE {ep.ate_rmse:.3f} m -> {out}")


# -- replay ------------------------------------------------------------------------------
def truth_at_capture(rec) -> np.ndarray:
    """The true pose at each frame's capture stamp, interpolated from the truth sampled when the frame
    was handled (later by the camera latency), in the odometry frame of the first frame."""
    now, stamp, truth = rec["now"], rec["stamp"], rec["truth"]
    th = np.unwrap(truth[:, 2])
    xyt = np.column_stack([np.interp(stamp, now, truth[:, 0]), np.interp(stamp, now, truth[:, 1]),
                           np.interp(stamp, now, th)])
    o0, t0 = rec["odom"][0], xyt[0]
    d = xyt - t0
    c, s = math.cos(o0[2] - t0[2]), math.sin(o0[2] - t0[2])
    return np.column_stack([o0[0] + c * d[:, 0] - s * d[:, 1], o0[1] + s * d[:, 0] + c * d[:, 1], o0[2] + d[:, 2]])


def replay(rec, settings: dict) -> dict:
    """Feed a recording through a localiser with ``settings``; errors against truth and its stats."""
    from fetchd.drivers.types import Pose2D
    from fetchd.localisation.localiser import Localiser

    odom, stamps = rec["odom"], rec["stamp"]
    offsets = np.concatenate([[0], np.cumsum(rec["sizes"])])
    scans = {int(f): rec["points"][offsets[i]:offsets[i + 1]] for i, f in enumerate(rec["kf_frame"])}
    empty = np.zeros((0, 2))
    loc = Localiser({"localisation": settings}, Pose2D(*odom[0]))
    est, cpu = [], []
    for i in range(len(stamps)):
        c0 = time.process_time()
        update = loc.update(Pose2D(*odom[i]), scans.get(i, empty), float(stamps[i]))
        if update.keyframe is not None:
            cpu.append((time.process_time() - c0) * 1e3)
        est.append((update.pose.x, update.pose.y))
    truth = truth_at_capture(rec)[:, :2]
    est = np.array(est)
    return {"start": _rmse(est, truth), "aligned": _rmse(_aligned(est, truth), truth),
            "odom": _rmse(odom[:, :2], truth), "stats": loc.stats(), "cpu": cpu,
            "keyframes": loc.stats()["keyframes"], "recorded": len(scans)}


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def _aligned(est: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``est`` moved by the rigid transform that best fits it to ``truth`` (least squares, Horn)."""
    me, mt = est.mean(axis=0), truth.mean(axis=0)
    u, _, vt = np.linalg.svd((est - me).T @ (truth - mt))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rot = vt.T @ np.diag([1.0, d]) @ u.T
    return (est - me) @ rot.T + mt


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", action="store_true", help="drive the worlds and log their scans first")
    ap.add_argument("--seeds", nargs="+", default=["1-3"], help="world seeds to record: N, A-B, or several")
    ap.add_argument("--knobs", nargs="+", default=["off", "on"], choices=["off", "on"])
    ap.add_argument("--dir", type=Path, default=DEFAULT_DIR, help=f"where the logs are (default {DEFAULT_DIR})")
    ap.add_argument("--sim-timeout", type=float, default=600.0, help="per leg, seconds of sim time")
    ap.add_argument("--jobs", type=int, default=1, help="recordings run at once, each in its own process")
    ap.add_argument("--set", action="append", default=[], metavar="localisation.KEY=VALUE",
                    help="override a [localisation] setting of fetchd's side (not the peer's)")
    args = ap.parse_args()
    try:
        ours = parse_sets(args.set).get("localisation", {})
        seeds = parse_seeds(args.seeds)
    except ValueError as exc:
        ap.error(str(exc))
    if args.record:
        args.dir.mkdir(parents=True, exist_ok=True)
        tasks = [(seed, knobs, args.dir / f"seed{seed}-{knobs}.npz", args.sim_timeout)
                 for knobs in args.knobs for seed in seeds]
        if args.jobs == 1:
            for task in tasks:
                print(record(*task), flush=True)
        else:
            import concurrent.futures
            import multiprocessing
            with concurrent.futures.ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn"),
                                                        max_tasks_per_child=1) as pool:
                for line in pool.map(_record_task, tasks):
                    print(line, flush=True)
    files = sorted(glob.glob(str(args.dir / "seed*-*.npz")))
    if not files:
        print(f"no recordings in {args.dir}: run with --record first", file=sys.stderr)
        return 1
    from fetchd.localisation import correlative
    correlative.warm_up()
    print(f"{len(files)} recordings in {args.dir}; ATE RMSE in m over every frame (start-aligned / best-fit aligned)")
    print(f"{'recording':16} {'kf':>4} {'odometry':>8}   {'fetchd':>13} {'calib':>12} {'ms p50/p95':>10}   "
          f"{'slips':>5}   {'peer (the localiser before)':>28}")
    rows = []
    for fn in files:
        rec = dict(np.load(fn))
        a, b = replay(rec, ours), replay(rec, PEER)
        cal = a["stats"]["calibration"]
        rows.append((str(rec["knobs"]), a, b))
        print(f"{Path(fn).stem:16} {a['keyframes']:4d} {a['odom']:8.3f}   {a['start']:6.3f}/{a['aligned']:6.3f} "
              f"{cal['scale']:5.3f}/{cal['drift_deg_per_m']:+5.2f} "
              f"{np.percentile(a['cpu'], 50):4.1f}/{np.percentile(a['cpu'], 95):4.1f} {a['stats']['slips']:5d}   "
              f"{b['start']:6.3f}/{b['aligned']:6.3f} {np.percentile(b['cpu'], 50):4.1f}/{np.percentile(b['cpu'], 95):4.1f}",
              flush=True)
    for knobs in ("off", "on"):
        sel = [(a, b) for k, a, b in rows if k == knobs]
        if not sel:
            continue
        mean = lambda side, key: float(np.mean([r[side][key] for r in sel]))   # noqa: E731
        cpu = np.concatenate([a["cpu"] for a, _ in sel])
        print(f"knobs {knobs:3}, {len(sel)} episodes, mean ATE: fetchd {mean(0, 'start'):.3f} / {mean(0, 'aligned'):.3f}, "
              f"peer {mean(1, 'start'):.3f} / {mean(1, 'aligned'):.3f}, odometry alone "
              f"{float(np.mean([a['odom'] for a, _ in sel])):.3f}; fetchd CPU per keyframe p50 "
              f"{np.percentile(cpu, 50):.1f} ms, p95 {np.percentile(cpu, 95):.1f} ms (goal: ATE < 0.10 m, < 15 ms)")
    return 0


def _record_task(task) -> str:
    return record(*task)


if __name__ == "__main__":
    sys.exit(main())
