#!/usr/bin/env python3
"""Localisation cost per keyframe and accuracy: fetchd's branch-and-bound search vs the exhaustive one.

Both run the whole :class:`~fetchd.localisation.localiser.Localiser` (keyframes,
field, search, refinement, pose graph, loop closures) on the same drives: the
synthetic furnished room of ``tests/localisation/synthetic.py``, driven round a
4 m square (a spin, then ``--laps`` laps), with odometry drifting as the
simulator's realism knobs make it (3 % scale, 2°/m heading) and seeded range
noise. The peer is the plain brute-force correlative search at full resolution:
every pose of the same lattice scored (``search_levels = 1`` and
``loop_search_levels = 1``), which the branch and bound must match pose for pose.
The two alternate drive by drive, so the machine's load falls on both alike;
ratios within one run are the figures to read.

Figures per keyframe: wall and CPU (this process) milliseconds, p50 and p95
(goal: under 15 ms on this machine), and the absolute trajectory error against
truth (RMSE, m) of the corrected pose online, of the keyframes after the last
optimisation, and of odometry alone (goal: corrected under 0.10 m); then the
same drives with exact odometry, where any error is the localiser's own (a
match it believed over odometry that was right); then both again with the
match ambiguity and the odometry calibration off (the localiser before them,
a second peer). Then the
search alone, both kernels on the same lattices (keyframe and loop closure
windows): milliseconds, nodes or poses scored, and whether they agree.

    .venv/bin/python bench/localisation.py [--seeds 1-4] [--fov 60,80] [--laps 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fetchd.localisation import correlative  # noqa: E402
from fetchd.localisation.keyframes import union  # noqa: E402
from fetchd.localisation.likelihood import LikelihoodField  # noqa: E402
from fetchd.localisation.localiser import Localiser  # noqa: E402
from fetchd.localisation.matcher import MatchConfig, _lattice  # noqa: E402
from fetchd.localisation.se2 import between, compose  # noqa: E402
from tests.localisation.synthetic import ate, drifted_odometry, furnished_room, scan, square_path  # noqa: E402

PEERS = {
    "fetchd (branch and bound)": {},
    "exhaustive search (peer)": {"search_levels": 1, "loop_search_levels": 1},
}
#: the localiser without the match ambiguity and the odometry calibration: the accuracy peer
PLAIN = {"ambiguity_margin": 0.0, "calibrate_odometry": False}


def seeds(text: str) -> list[int]:
    """``"1-4"`` or ``"1,3,7"`` as a list of seeds."""
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    if not out:
        raise argparse.ArgumentTypeError(f"no seeds in {text!r} (give e.g. 1-4 or 1,3,7)")
    return out


def drive(config: dict, truth, odom, scans) -> dict:
    """One drive: per-keyframe wall and CPU ms, and the ATEs."""
    loc = Localiser({"localisation": config}, odom[0])
    wall, cpu, poses = [], [], []
    for k, (o, pts) in enumerate(zip(odom, scans)):
        w0, c0 = time.perf_counter(), time.process_time()
        update = loc.update(o, pts, k / 5.0)
        c1, w1 = time.process_time(), time.perf_counter()
        poses.append(update.pose)
        if update.keyframe is not None:
            wall.append((w1 - w0) * 1e3)
            cpu.append((c1 - c0) * 1e3)
    kf_truth = [truth[int(round(kf.stamp * 5.0))] for kf in loc.keyframes]
    st = loc.stats()
    return {"wall": wall, "cpu": cpu, "online": ate(poses, truth)[0],
            "keyframes": ate([kf.pose for kf in loc.keyframes], kf_truth)[0],
            "closures": st["loop_closures"], "accepted": st["matches_ok"] + st["matches_partial"],
            "n": st["keyframes"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=seeds, default=seeds("1-3"), help="range-noise seeds, e.g. 1-4 or 1,3")
    ap.add_argument("--fov", default="60,80", help="camera fields of view to drive with, degrees")
    ap.add_argument("--laps", type=int, default=2)
    args = ap.parse_args()
    fovs = [float(f) for f in args.fov.split(",")]
    print(f"numba kernels ready in {correlative.warm_up():.2f} s (not timed below)")
    truth = square_path(laps=args.laps)
    odom = drifted_odometry(truth)
    segs = furnished_room()
    runs: dict[str, list[dict]] = {name: [] for name in PEERS}
    accuracy: dict[tuple[str, str], list[float]] = {}
    for seed in args.seeds:
        for fov in fovs:
            rng = np.random.default_rng(seed)
            scans = [scan(segs, t, fov, 160, rng=rng) for t in truth]
            for name, config in PEERS.items():
                runs[name].append(drive(config, truth, odom, scans))
            for name, config in (("fetchd", {}), ("without ambiguity and calibration", PLAIN)):
                accuracy.setdefault((name, "drifting"), []).append(
                    runs[next(iter(PEERS))][-1]["online"] if not config else drive(config, truth, odom, scans)["online"])
                accuracy.setdefault((name, "exact"), []).append(drive(config, truth, list(truth), scans)["online"])
    odo = ate(odom, truth)[0]
    print(f"{len(args.seeds)} seeds x {len(fovs)} fields of view, {args.laps} laps of a 4 m square "
          f"({runs[next(iter(PEERS))][0]['n']} keyframes a drive); odometry alone ATE {odo:.3f} m")
    print(f"{'':27s} {'wall p50':>9s} {'p95':>7s} {'cpu p50':>8s} {'p95':>7s}   {'ATE online':>10s} "
          f"{'keyframes':>9s} {'worst':>6s}  loops")
    cpu50 = {}
    for name, rs in runs.items():
        wall = np.concatenate([r["wall"] for r in rs])
        cpu = np.concatenate([r["cpu"] for r in rs])
        online = np.array([r["online"] for r in rs])
        kfs = np.array([r["keyframes"] for r in rs])
        cpu50[name] = np.percentile(cpu, 50)
        print(f"{name:27s} {np.percentile(wall, 50):7.1f}ms {np.percentile(wall, 95):5.1f}ms "
              f"{np.percentile(cpu, 50):6.1f}ms {np.percentile(cpu, 95):5.1f}ms   {online.mean():8.3f} m "
              f"{kfs.mean():7.3f} m {online.max():5.3f}  {sum(r['closures'] for r in rs)}")
    ours, peer = cpu50.values()
    print(f"CPU per keyframe, p50: fetchd {ours:.1f} ms, the exhaustive search {peer:.1f} ms (goal: under 15 ms)")
    print("corrected-pose ATE online, mean (worst) over the drives:")
    for name in ("fetchd", "without ambiguity and calibration"):
        d, e = np.array(accuracy[(name, "drifting")]), np.array(accuracy[(name, "exact")])
        print(f"  {name:35s} drifting odometry {d.mean():.3f} m ({d.max():.3f})   exact odometry {e.mean():.3f} m "
              f"({e.max():.3f}; the localiser's own error: it should stay near 0)")
    search_only(truth, odom, segs)


def search_only(truth, odom, segs) -> None:
    """The search alone, both kernels on the same lattices: each keyframe of one drive matched against
    the 20 before it (at their final poses) from its odometry prediction, with the keyframe window and
    with the loop closure's wider one."""
    loc = Localiser({}, odom[0])
    rng = np.random.default_rng(1)
    for k, (o, t) in enumerate(zip(odom, truth)):
        loc.update(o, scan(segs, t, 70.0, 160, rng=rng), k / 5.0)
    kfs = loc.keyframes
    s = loc.settings
    for label, mc in (("keyframe window", MatchConfig.of(s)), ("loop closure window", MatchConfig.loop(s))):
        t_bb = t_ex = 0.0
        nodes = poses = same = 0
        for k in range(1, len(kfs)):
            pts, nrm, planar = union(kfs[max(0, k - 20):k])
            field = LikelihoodField.from_points(pts, s.field_resolution, s.field_sigma, s.field_margin, nrm, planar)
            prior = compose(kfs[k - 1].pose, between(kfs[k - 1].odom, kfs[k].odom))
            _, _, reach, base, bounds, wp = _lattice(field, kfs[k].points, prior, mc)
            c0 = time.process_time()
            bb = correlative.branch_and_bound(bounds, wp, base, reach)
            c1 = time.process_time()
            ex = correlative.exhaustive(bounds, wp, base, reach)
            c2 = time.process_time()
            t_bb, t_ex = t_bb + c1 - c0, t_ex + c2 - c1
            nodes, poses, same = nodes + bb[2], poses + ex[2], same + (bb[:2] == ex[:2])
        n = len(kfs) - 1
        print(f"search alone, {label}: branch and bound {t_bb / n * 1e3:.2f} ms ({nodes / n:.0f} nodes scored), "
              f"exhaustive {t_ex / n * 1e3:.2f} ms ({poses / n:.0f} poses): {t_ex / t_bb:.1f}x; "
              f"same pose {same}/{n}")


if __name__ == "__main__":
    main()
