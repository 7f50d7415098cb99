#!/usr/bin/env python3
"""Simulator speed: real-time factor of a scripted drive, and render cost per frame.

The scripted drive runs fetchd's own 50 Hz ControlLoop on the sim's lockstep
clock (the loop's sleeping steps physics at 240 Hz) on its thread, while a
reader thread pulls camera frames as perception would; the base drives a
square-ish path in home-1. The real-time factor is sim seconds per wall
second. Each configuration prints beside its peers in the same run, so the
cost of the camera (and of its resolution and rate) is read off directly:

    .venv/bin/python bench/sim_rtf.py [--seconds 20]

Render cost is the mean wall time of one tiny-renderer frame (colour, depth
and the depth linearisation) from the robot's start pose in home-1.

pybullet holds the GIL and the simulator holds one lock around every pybullet
call, so a render and a physics step never overlap: on any number of cores
the RTF is bounded by 1 / (physics per sim second + renders per sim second ×
render time). On this class of machine physics and the 50 Hz loop cost well
under 0.1 s per sim second, so the camera's resolution and rate decide it.

Measured on the 2-core development machine (shared, load ≈ 2): render 85–88 ms
at 640×480 and 22–25 ms at 320×240; RTF 1.9× at 640×480 @ 5 Hz (the bound is
2.0×: 5 × 85 ms + 70 ms of physics per sim second), 5.3× at 320×240 @ 5 Hz,
4.1× at 640×480 @ 2 Hz, 1.0× at 640×480 @ 10 Hz and 14× without a camera
reader. So the 3× goal holds at 320×240 @ 5 Hz or 640×480 @ ≤ 3 Hz, not at
640×480 @ 5 Hz on the tiny renderer, whose cost is mostly per pixel (an empty
scene still costs ~50 ms at 640×480).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fetchd import config  # noqa: E402
from fetchd.control.loop import ControlLoop  # noqa: E402
from fetchd.errors import DriverError  # noqa: E402
from fetchd.sim_driver import SimProvider  # noqa: E402

#: the scripted drive: (seconds, linear m/s, angular rad/s), repeated
SCRIPT = ((3.0, 0.3, 0.0), (math.pi, 0.0, 0.5), (2.0, 0.25, 0.2), (2.0, 0.0, -0.6))


def command_at(t: float) -> tuple[float, float]:
    total = sum(seg[0] for seg in SCRIPT)
    t %= total
    for seconds, linear, angular in SCRIPT:
        if t < seconds:
            return linear, angular
        t -= seconds
    return 0.0, 0.0


def run_drive(seconds: float, width: int, height: int, rate_hz: float, camera: bool) -> dict:
    cfg = config.merge(config.defaults(), {"drivers": {"default": "sim"},
                                           "sim": {"camera_width": width, "camera_height": height,
                                                   "camera_rate_hz": rate_hz}})
    provider = SimProvider(cfg)
    clock = provider.clock()
    base = provider.create("base", clock)
    cam = provider.create("camera", clock)
    base.open()
    cam.open()
    frames = []
    done = threading.Event()

    def tick(now: float) -> None:
        linear, angular = command_at(now)
        base.set_velocity(linear, angular, now + 0.5)
        base.odometry()

    def reader() -> None:
        while not done.is_set():
            try:
                frames.append(cam.read(1.0).stamp)
            except DriverError:
                if done.is_set():
                    return

    loop = ControlLoop(clock, 50.0, tick, name="bench-loop")
    worker = threading.Thread(target=reader, daemon=True) if camera else None
    start_sim = clock.now()
    t0 = time.perf_counter()
    loop.start()
    if worker is not None:
        worker.start()
    while clock.now() - start_sim < seconds:
        time.sleep(0.05)        # the benchmark's own wall-clock wait; the loop thread paces the sim
    loop.stop(timeout=5.0)
    wall = time.perf_counter() - t0
    sim_time = clock.now() - start_sim
    done.set()
    clock.release_pacer()
    if worker is not None:
        worker.join(timeout=5.0)
    stats = loop.stats.to_dict()
    odo = base.odometry()
    base.close()
    cam.close()
    provider.close()
    return {"rtf": sim_time / wall, "sim_s": sim_time, "wall_s": wall, "frames": len(frames),
            "frame_hz": len(frames) / sim_time, "overruns": stats.get("overruns", 0),
            "odometry_m": math.hypot(odo.pose.x, odo.pose.y)}


def render_ms(width: int, height: int, n: int) -> float:
    cfg = config.merge(config.defaults(), {"sim": {"camera_width": width, "camera_height": height}})
    provider = SimProvider(cfg)
    clock = provider.clock()
    cam = provider.create("camera", clock)
    cam.open()
    cam.read(1.0)                                   # warm up (texture upload, first allocation)
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        cam._render()                                # the render alone, without waiting for sim time
        times.append((time.perf_counter() - t0) * 1000.0)
    cam.close()
    provider.close()
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="sim seconds per drive")
    ap.add_argument("--renders", type=int, default=20, help="frames per render-cost measurement")
    args = ap.parse_args(argv)
    print("render cost per frame (ER_TINY_RENDERER, home-1 start view, median):")
    for w, h in ((640, 480), (320, 240)):
        print(f"  {w}x{h}: {render_ms(w, h, args.renders):6.1f} ms")
    print(f"\nreal-time factor, {args.seconds:.0f} s scripted drive in home-1, 50 Hz ControlLoop, physics 240 Hz:")
    configs = [("camera 640x480 @ 5 Hz (the goal's configuration)", 640, 480, 5.0, True),
               ("camera 320x240 @ 5 Hz", 320, 240, 5.0, True),
               ("camera 640x480 @ 2 Hz", 640, 480, 2.0, True),
               ("camera 640x480 @ 10 Hz", 640, 480, 10.0, True),
               ("no camera reader (physics + loop only)", 640, 480, 5.0, False)]
    for label, w, h, rate, camera in configs:
        r = run_drive(args.seconds, w, h, rate, camera)
        print(f"  {label:50s} RTF {r['rtf']:5.2f}x  ({r['sim_s']:.1f} sim s in {r['wall_s']:.1f} s wall, "
              f"{r['frames']} frames = {r['frame_hz']:.1f} Hz, loop overruns {r['overruns']}, "
              f"odometry {r['odometry_m']:.2f} m from start)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
