"""``fetchd hil run``: scenarios against a real ``fetchd run --driver hil`` child, judged on wires and truth.

One daemon serves the module (it starts in seconds, not per test); every
fault scenario clears its fault and resets the latch, so the next one starts
healthy -- which each checks ("starts healthy"). The CAN silence, serial
unplug and camera stop scenarios run in the fast suite (seconds each); the
square, the other faults, the joint scenarios and the search are ``slow``.
"""

from __future__ import annotations

import json

import pytest

from fetchd import config as config_mod
from fetchd.cli import hil_cmd  # noqa: F401  (registers `fetchd hil`)
from fetchd.cli.fetchd_main import main
from fetchd.daemon.launcher import DaemonProcess
from fetchd.hil.faults import FAULTS

FAST_FAULTS = ("can-silence", "serial-unplug", "camera-stop")


def _start(tmp_path_factory):
    state = tmp_path_factory.mktemp("hil")
    cfg = config_mod.load(None, {"drivers": {"default": "hil"},
                                 "sim": {"camera_width": 160, "camera_height": 120},
                                 "control": {"health_rate_hz": 50.0},
                                 # a scenario's call connection may wait out a slow reset on a loaded
                                 # machine; an idle close mid-scenario is not what is under test
                                 "daemon": {"idle_timeout": 0.0}})
    path = state / "hil.toml"
    path.write_text(config_mod.to_toml(cfg, with_docs=False))
    proc = DaemonProcess(["--state-dir", str(state)], config_path=str(path))
    proc.start(ready_timeout=180.0)
    return proc, str(path)


def _stop(proc) -> None:
    try:
        assert proc.terminate() == 0
    finally:
        proc.close()


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    proc, path = _start(tmp_path_factory)
    yield proc, path
    _stop(proc)


def run(daemon, capsys, scenario: str, *extra: str) -> tuple[int, dict]:
    proc, config = daemon
    code = main(["hil", "run", scenario, "--json", "--socket", proc.socket_path, "--config", config, *extra])
    report = json.loads(capsys.readouterr().out)
    return code, report


def failed(report: dict) -> list[str]:
    return [f"{c['name']}: {c['detail']}" for c in report["checks"] if not c["passed"]]


@pytest.mark.parametrize("name", FAST_FAULTS)
def test_fast_fault_scenarios_latch_zero_the_wire_in_time_and_recover(daemon, capsys, name):
    code, report = run(daemon, capsys, name)
    assert report["passed"] and code == 0, failed(report)
    figures = report["figures"]
    assert figures["moving_at_fault"] is True
    assert 0.0 <= figures["fault_to_zero_s"] <= figures["budget_s"]
    names = {c["name"] for c in report["checks"]}
    assert {"FAULT latched", "zero command on the wire", "the reason names the device and the fault",
            "recovers after the fault is cleared"} <= names


def test_an_unknown_scenario_is_a_usage_error(daemon, capsys):
    proc, config = daemon
    assert main(["hil", "run", "moonwalk", "--socket", proc.socket_path, "--config", config]) == 2
    assert "unknown scenario 'moonwalk'" in capsys.readouterr().err


@pytest.mark.slow
def test_square_closes_by_odometry_and_by_truth(daemon, capsys):
    code, report = run(daemon, capsys, "square")
    assert report["passed"] and code == 0, failed(report)
    assert report["figures"]["set_input_vel_frames"] > 100


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in FAULTS if n not in FAST_FAULTS])
def test_every_other_fault_scenario(daemon, capsys, name):
    code, report = run(daemon, capsys, name)
    assert report["passed"] and code == 0, failed(report)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["head-sweep", "arm-reach"])
def test_joint_scenarios(daemon, capsys, scenario):
    code, report = run(daemon, capsys, scenario)
    assert report["passed"] and code == 0, failed(report)


@pytest.mark.slow
def test_a_fault_during_the_square(daemon, capsys):
    code, report = run(daemon, capsys, "square", "--fault", "can-watchdog-trip")
    assert report["passed"] and code == 0, failed(report)


@pytest.mark.slow
def test_search_approaches_a_banana_in_home_1(daemon, capsys):
    code, report = run(daemon, capsys, "search")
    assert report["passed"] and code == 0, failed(report)
    assert report["figures"]["distance_to_target_m"] <= 1.2
