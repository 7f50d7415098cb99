#!/usr/bin/env python3
"""Hardware-in-the-loop benchmark: the wires' latencies and the harness's real-time factor.

Four figures, each beside its peer in the same run:

* **CAN command-to-wire latency** (p50/p99): ``set_velocity()`` on the ``can``
  base until the ODrive emulator has the Set_Input_Vel frame, on a real-time
  rig (python-can ``virtual`` wire, emulator on its own thread).
* **Arm sync-read time** (p50/p99): one GroupSyncRead of the state block of
  the eight servos through the driver's port, against the Dynamixel emulator
  on a pty.
* **RealSense-path frame latency** (p50/p99): from the source producing a
  frame to ``read()`` returning it (software device, ``rs.align``, the
  driver's queue), on the synthetic scene in real time. (Inside the harness the
  sim camera's frame is held in sim time until it is read, so there it is 0.)
* **Real-time factor of the square scenario**: ``fetchd hil run square``
  against a ``hil`` daemon and the same scenario against a plain ``sim``
  daemon, sim seconds per wall second of the scenario.

    .venv/bin/python bench/hil.py [--samples 300] [--width 320 --height 240] [--skip-square]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fetchd import config as config_mod  # noqa: E402
from fetchd.clock import MonotonicClock  # noqa: E402


def can_latency(samples: int) -> dict:
    from fetchd.hil.odrive_latency import command_to_wire_latency
    from fetchd.hil.odrive_rig import emulated_can_base
    provider = emulated_can_base(MonotonicClock())
    base = provider.create("base", MonotonicClock())
    try:
        base.open()
        geometry = provider.geometry
        out = command_to_wire_latency(base, provider.emulator, provider.settings.left_node,
                                      lambda v, w: geometry.wheel_rev_s(v, w)[0], samples=samples)
    finally:
        base.close()
        provider.close()
    return {"samples": out["samples"], "p50_ms": out["p50"] * 1e3, "p99_ms": out["p99"] * 1e3}


def sync_read(samples: int) -> dict:
    from fetchd.hil.dynamixel_emulator import DynamixelEmulator
    from fetchd.hil.dynamixel_plant import KinematicJointPlant
    from fetchd.hil.dynamixel_timing import time_sync_reads
    ids = (1, 2, 3, 4, 5, 6, 7, 8)
    plant = KinematicJointPlant(MonotonicClock(), {i: 0.0 for i in ids})
    with DynamixelEmulator(ids, plant) as emulator:
        return time_sync_reads(emulator.port, ids, samples=samples).to_dict()


def frame_latency(frames: int) -> dict:
    from fetchd.hil.realsense_latency import synthetic_frame_latency
    return synthetic_frame_latency(frames=frames, width=640, height=480, fps=30).to_dict()


def square_rtf(driver: str, width: int, height: int) -> dict:
    from fetchd.daemon.client import connect
    from fetchd.daemon.launcher import DaemonProcess
    from fetchd.hil import scenarios
    state = Path(tempfile.mkdtemp(prefix=f"fetchd-bench-{driver}-"))
    cfg = config_mod.load(None, {"drivers": {"default": driver},
                                 "sim": {"camera_width": width, "camera_height": height},
                                 "control": {"health_rate_hz": 50.0}})
    path = state / "bench.toml"
    path.write_text(config_mod.to_toml(cfg, with_docs=False))
    daemon = DaemonProcess(["--state-dir", str(state)], config_path=str(path))
    try:
        daemon.start(ready_timeout=180.0)
        with connect(daemon.socket_path, timeout=60.0) as client:
            report = scenarios.run(scenarios.HilSession(client, cfg, daemon.socket_path), "square")
    finally:
        daemon.terminate()
        daemon.close()
    f = report.figures
    return {"passed": report.passed, "rtf": f.get("real_time_factor"), "sim_s": f.get("sim_time_s"),
            "wall_s": f.get("wall_time_s"), "closure_truth_cm": 100 * f.get("closure_error_truth_m", float("nan"))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=300, help="CAN commands and sync reads to time")
    ap.add_argument("--frames", type=int, default=100, help="RealSense frames to time")
    ap.add_argument("--width", type=int, default=320, help="sim camera width for the square runs")
    ap.add_argument("--height", type=int, default=240, help="sim camera height for the square runs")
    ap.add_argument("--skip-square", action="store_true", help="only the wire latencies")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out = {"can_command_to_wire": can_latency(args.samples), "arm_sync_read": sync_read(args.samples),
           "realsense_frame_latency": frame_latency(args.frames)}
    if not args.skip_square:
        out["square_hil"] = square_rtf("hil", args.width, args.height)
        out["square_sim"] = square_rtf("sim", args.width, args.height)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    rows = [("CAN command -> wire (virtual, real time)", out["can_command_to_wire"], "ms"),
            ("arm GroupSyncRead, 8 servos (pty)", out["arm_sync_read"], "ms"),
            ("RealSense frame latency 640x480@30 (real time)", out["realsense_frame_latency"], "ms")]
    print(f"{'measure':50s} {'p50':>9s} {'p99':>9s} {'n':>6s}")
    for name, d, _ in rows:
        n = d.get("samples", d.get("frames"))
        print(f"{name:50s} {d['p50_ms']:8.3f}  {d['p99_ms']:8.3f}  {n:6d}")
    if not args.skip_square:
        print(f"\n{'square scenario, ' + str(args.width) + 'x' + str(args.height):50s} {'RTF':>9s} "
              f"{'sim s':>9s} {'wall s':>9s} {'truth cm':>9s} pass")
        for name in ("hil", "sim"):
            d = out[f"square_{name}"]
            print(f"{'driver ' + name:50s} {d['rtf']:8.2f}x {d['sim_s']:9.1f} {d['wall_s']:9.1f} "
                  f"{d['closure_truth_cm']:9.2f} {d['passed']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
