#!/usr/bin/env python3
"""Simulator speed for the benches: render cost per frame and a daemon episode's real-time factor.

Every figure prints beside its peer from the same run, so ratios do not depend
on how loaded the shared machine happens to be:

* **render cost**: median wall time of one camera frame (``SimCamera._render``:
  the render plus the colour/depth conversions) from the robot's start view in
  ``home-1``, for each renderer (``sim.renderer``: ``tiny``, ``egl``) at
  640×480 and 320×240, and the share of it spent outside ``getCameraImage``;
* **loop rate**: the periods a 50 Hz ControlLoop gets on the sim clock at
  240 Hz physics (the default) and 250 Hz (a multiple of 50), beside what
  ``status`` would say;
* **real-time factor** of a whole in-process sim daemon (control loop,
  perception on every frame with the ground-truth detector, mapping and
  navigation — :func:`fetchd.testing.episode.sim_daemon`, as
  ``bench/nav_worlds.py`` runs it) exploring ``home-1`` for ``--seconds`` of sim
  time with the camera at 640×480 @ 5 Hz, per renderer. RTF = sim s / wall s.

    .venv/bin/python bench/sim_speed.py [--seconds 60] [--renders 15] [--renderers tiny egl]
                                        [--skip-episode]

A renderer that cannot start here (no EGL) is reported and skipped.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fetchd import config  # noqa: E402
from fetchd.control.loop import ControlLoop  # noqa: E402
from fetchd.errors import DriverUnavailable  # noqa: E402
from fetchd.sim_driver import SimProvider  # noqa: E402


def render_cost(renderer: str, width: int, height: int, n: int) -> dict:
    """Median ms per frame, and the part of it outside pybullet's render call."""
    import pybullet as p
    cfg = config.merge(config.defaults(), {"sim": {"camera_width": width, "camera_height": height,
                                                   "renderer": renderer}})
    provider = SimProvider(cfg)
    try:
        clock = provider.clock()
        cam = provider.create("camera", clock)
        cam.open()
        cam.read(1.0)                                 # warm up (texture upload, first allocation)
        inner: list[float] = []
        real = p.getCameraImage

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return real(*a, **k)
            finally:
                inner.append(time.perf_counter() - t0)
        totals = []
        p.getCameraImage = timed
        try:
            for _ in range(n):
                t0 = time.perf_counter()
                cam._render()                          # the render alone, without waiting for sim time
                totals.append(time.perf_counter() - t0)
        finally:
            p.getCameraImage = real
        cam.close()
    finally:
        provider.close()
    total, render = statistics.median(totals) * 1e3, statistics.median(inner) * 1e3
    return {"ms": total, "render_ms": render, "other_ms": total - render}


def loop_rate(physics_hz: float, ticks: int = 200) -> dict:
    """The periods a 50 Hz ControlLoop really gets on a sim clock stepping at ``physics_hz``."""
    cfg = config.merge(config.defaults(), {"sim": {"physics_hz": physics_hz, "camera_width": 160,
                                                   "camera_height": 120}})
    provider = SimProvider(cfg)
    try:
        starts: list[float] = []
        loop = ControlLoop(provider.clock(), 50.0, starts.append)
        for _ in range(ticks):
            loop.step()
        periods = [b - a for a, b in zip(starts, starts[1:])]
        return {**loop.stats.to_dict(), "mean_hz": (len(starts) - 1) / (starts[-1] - starts[0]),
                "min_ms": min(periods) * 1e3, "max_ms": max(periods) * 1e3}
    finally:
        provider.close()


def episode_rtf(renderer: str, seconds: float, width: int = 640, height: int = 480, rate: float = 5.0) -> dict:
    """A sim daemon exploring home-1 (mapped mode, frontier by frontier) for ``seconds`` of sim time."""
    from fetchd.testing.episode import sim_daemon
    daemon = sim_daemon({"sim": {"world": "home-1", "camera_width": width, "camera_height": height,
                                 "camera_rate_hz": rate, "renderer": renderer}}, "fetchd-simspeed-")
    daemon.start()
    try:
        provider = daemon.drivers.providers["sim"]
        clock, camera = provider.clock(), provider.created["camera"]
        sim0, frames0, wall0 = clock.now(), camera.frames_rendered, time.perf_counter()
        daemon.navigator.explore("start")
        while clock.now() - sim0 < seconds:
            time.sleep(0.1)     # the bench's own wall-clock poll; the daemon's loop paces the sim
            if time.perf_counter() - wall0 > 20 * seconds + 120:
                raise RuntimeError("episode made no progress")
        wall, sim_s = time.perf_counter() - wall0, clock.now() - sim0
        frames = camera.frames_rendered - frames0
        loop = daemon.robot.loop.stats.to_dict()
        nav = daemon.navigator.status()
    finally:
        daemon.shutdown()
    return {"rtf": sim_s / wall, "sim_s": sim_s, "wall_s": wall, "frames": frames,
            "loop_hz": loop.get("measured_hz", float("nan")), "job": (nav.get("job") or {}).get("kind", "none")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="sim seconds per daemon episode")
    ap.add_argument("--renders", type=int, default=15, help="frames per render-cost figure")
    ap.add_argument("--renderers", nargs="+", default=["tiny", "egl"], choices=["tiny", "egl"])
    ap.add_argument("--skip-episode", action="store_true", help="render cost and loop rate only")
    args = ap.parse_args(argv)
    usable = []
    print("render cost per frame, home-1 start view, median (render call + conversions):")
    for renderer in args.renderers:
        for w, h in ((640, 480), (320, 240)):
            try:
                r = render_cost(renderer, w, h, args.renders)
            except DriverUnavailable as exc:
                print(f"  {renderer:4} {w}x{h}: unavailable here: {exc}")
                break
            if (w, h) == (640, 480):
                usable.append(renderer)
                base = r["ms"] if renderer == args.renderers[0] else base
            print(f"  {renderer:4} {w}x{h}: {r['ms']:6.1f} ms  (getCameraImage {r['render_ms']:.1f} ms, "
                  f"conversions {r['other_ms']:.1f} ms)"
                  + (f"  {base / r['ms']:.1f}x faster than {args.renderers[0]}" if (w, h) == (640, 480)
                     and renderer != args.renderers[0] else ""), flush=True)
    print("\ncontrol loop at 50 Hz on the sim clock (200 ticks):")
    default_hz = config.defaults()["sim"]["physics_hz"]
    for hz in sorted({240.0, 250.0, default_hz}):
        s = loop_rate(hz)
        print(f"  physics {hz:5.0f} Hz: periods {s['min_ms']:.2f}-{s['max_ms']:.2f} ms, p50 {s['p50_ms']:.2f} ms; "
              f"status measured_hz {s['measured_hz']:.2f} (mean), median_hz {s.get('median_hz', float('nan')):.2f} (1/p50), rate_hz {s['rate_hz']:.0f}; "
              f"true mean {s['mean_hz']:.2f} Hz" + ("  <- default" if hz == default_hz else ""), flush=True)
    if args.skip_episode:
        return 0
    print(f"\nreal-time factor: sim daemon exploring home-1 for {args.seconds:g} s of sim time, camera 640x480 @ 5 Hz, "
          f"ground-truth detector, exploring:")
    first = None
    for renderer in usable:
        r = episode_rtf(renderer, args.seconds)
        first = first or r["rtf"]
        print(f"  {renderer:4}: RTF {r['rtf']:5.2f}x  ({r['sim_s']:.1f} sim s in {r['wall_s']:.1f} s wall, "
              f"{r['frames']} frames, loop {r['loop_hz']:.2f} Hz, job at the end: {r['job']})"
              + (f"  {r['rtf'] / first:.2f}x the {usable[0]} RTF" if renderer != usable[0] else ""), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
