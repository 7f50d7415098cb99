"""Time per keyframe of the localiser on the drifted-square drive (a measurement, not a test).

Run from the repository root::

    .venv/bin/python -m tests.localisation.timing [--fov 70] [--laps 2] [--profile]

Scans are rendered before the clock starts, and the scan matching kernels are
compiled (or loaded from numba's cache) first, so only :meth:`Localiser.update`
is timed: wall time (what the navigator waits) and this process's CPU time, all
its threads (what the machine's other load does not inflate), per keyframe,
p50 / p95 / max. ``bench/localisation.py`` has the figures over several drives
beside the exhaustive search's.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np

from fetchd.localisation import correlative
from fetchd.localisation.localiser import Localiser

from .synthetic import ate, drifted_odometry, furnished_room, pose_error, scan, square_path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fov", type=float, default=70.0)
    ap.add_argument("--laps", type=int, default=2)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--profile", action="store_true", help="print the top of a cProfile of the updates")
    args = ap.parse_args()
    truth = square_path(laps=args.laps)
    odom = drifted_odometry(truth)
    rng = np.random.default_rng(args.seed)
    segs = furnished_room()
    scans = [scan(segs, t, args.fov, 160, rng=rng) for t in truth]
    print(f"scan matching kernels compiled (or loaded) in {correlative.warm_up():.2f} s, not timed")
    loc = Localiser({}, odom[0])
    wall, cpu, poses = [], [], []
    prof = cProfile.Profile() if args.profile else None
    for k, (o, pts) in enumerate(zip(odom, scans)):
        if prof:
            prof.enable()
        w0, c0 = time.perf_counter(), time.process_time()
        update = loc.update(o, pts, k / 5.0)
        c1, w1 = time.process_time(), time.perf_counter()
        if prof:
            prof.disable()
        poses.append(update.pose)
        if update.keyframe is not None:
            wall.append((w1 - w0) * 1e3)
            cpu.append((c1 - c0) * 1e3)
    st = loc.stats()
    for name, ms in (("wall", wall), ("cpu", cpu)):
        a = np.array(ms)
        print(f"{name:4s} ms per keyframe: p50 {np.percentile(a, 50):.1f}  p95 {np.percentile(a, 95):.1f}  "
              f"max {a.max():.1f}  mean {a.mean():.1f}  ({len(a)} keyframes)")
    kf_truth = [truth[int(round(kf.stamp * 5.0))] for kf in loc.keyframes]
    print(f"online ATE rmse/max {ate(poses, truth)[0]:.3f}/{ate(poses, truth)[1]:.3f} m, keyframes after "
          f"optimisation {ate([k.pose for k in loc.keyframes], kf_truth)[0]:.3f} m, odometry "
          f"{ate(odom, truth)[0]:.3f} m; final error {pose_error(poses[-1], truth[-1])[0]:.3f} m "
          f"(odometry {pose_error(odom[-1], truth[-1])[0]:.3f} m)")
    print({k: v for k, v in st.items() if k != "ms_per_keyframe"})
    if prof:
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)


if __name__ == "__main__":
    main()
