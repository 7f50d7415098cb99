"""Navigation in the simulator, through the whole daemon: find and reach targets in home-1.

The daemon runs in-process with the pybullet driver on the lockstep clock, with
the sim camera pacing to its reader (so runs are as fast as the CPU allows and
repeatable); success is judged on the simulator's ground truth, which the
robot's own logic never reads.
"""

import math
import tempfile
import threading

import pytest

pytest.importorskip("pybullet")

from fetchd import config as config_mod  # noqa: E402
from fetchd.daemon.app import Daemon  # noqa: E402
from fetchd.daemon.systemd import Notifier  # noqa: E402

STANDOFF = 0.35


def run_approach(target, mode="mapped", wall_timeout=400.0, **overrides):
    tmp = tempfile.mkdtemp(prefix="fetchd-nav-", dir="/tmp")
    cfg = config_mod.load(overrides={
        "daemon": {"socket": f"{tmp}/s.sock", "state_dir": tmp},
        "drivers": {"default": "sim"}, **overrides})
    daemon = Daemon(cfg, notifier=Notifier(None))
    done = threading.Event()
    results = []

    def on_event(ev):
        if ev.get("kind") == "navigation" and "result" in ev:
            results.append(ev)
            done.set()
    daemon.events.subscribe(on_event)
    daemon.start()
    try:
        daemon.navigator.approach(target, mode)
        assert done.wait(wall_timeout), f"no navigation result within {wall_timeout} s"
        truth = daemon.drivers.providers["sim"].truth.to_dict()
    finally:
        daemon.shutdown()
    robot = truth["robot"]
    distance = min(math.hypot(o["x"] - robot["x"], o["y"] - robot["y"])
                   for o in truth["objects"] if o["class"] == target)
    return results[0], distance


def test_mapped_mode_reaches_the_banana_in_home_1():
    result, distance = run_approach("banana")
    assert result["result"] == "reached", result["reason"]
    assert distance <= STANDOFF
    assert result["map"] and result["map"].endswith(".png")


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_mapped_mode_explores_into_another_room_and_reaches_the_bottle():
    result, distance = run_approach("bottle")
    assert result["result"] == "reached", result["reason"]
    assert distance <= STANDOFF


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_vision_mode_reaches_a_visible_target():
    result, distance = run_approach("banana", mode="vision")
    assert result["result"] == "reached", result["reason"]
    assert distance <= STANDOFF + 0.05


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_mapped_mode_with_realism_knobs_still_reaches_the_target():
    result, distance = run_approach("banana", sim={"camera_latency_ms": 150.0, "misregistration_px": 4,
                                                  "odom_scale_error": 0.03,
                                                  "odom_heading_drift_deg_per_m": 2.0})
    assert result["result"] == "reached", result["reason"]
    assert distance <= STANDOFF + 0.1
