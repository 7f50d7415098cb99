"""The real-robot example: config, unit drop-in, udev rules and the CAN network file.

A user copies these to a robot as they are, so they are checked here as the
robot would read them: the TOML by fetchd's own loader, the drop-in by
``systemd-analyze verify`` together with the unit it overrides.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import os
from pathlib import Path

import pytest

from fetchd import config as config_mod
from tests.systemd.test_units import INSTALLED_EXEC, SERVICE, SOCKET, fetchd_entry_point, needs_analyze, values

ROOT = Path(__file__).resolve().parents[2]
ROBOT_TOML = ROOT / "etc" / "fetchd.robot.toml"
DROPIN = ROOT / "systemd" / "fetchd.service.d" / "robot.conf"
RULES = ROOT / "systemd" / "99-fetchd.rules"
NETWORK = ROOT / "systemd" / "80-fetchd-can.network"


def test_robot_config_loads_and_names_the_real_drivers():
    cfg = config_mod.load(ROBOT_TOML)
    assert {k: cfg["drivers"][k] for k in ("camera", "base", "head", "arm")} == {
        "camera": "realsense", "base": "can", "head": "dynamixel", "arm": "dynamixel"}
    assert cfg["can"]["channel"] == "can0" and cfg["dynamixel"]["port"] == "/dev/dynamixel"


def test_dropin_runs_the_robot_config_and_waits_for_its_devices():
    exec_lines = values(DROPIN, "Service", "ExecStart")
    assert exec_lines == ["", f"{INSTALLED_EXEC} run --config /etc/fetchd/fetchd.robot.toml"], \
        "a drop-in must clear ExecStart before setting it"
    wants = " ".join(values(DROPIN, "Unit", "Wants")).split()
    assert "sys-subsystem-net-devices-can0.device" in wants and "dev-dynamixel.device" in wants
    # the CAN device the drop-in waits for is the one the config and the network file name
    assert re.search(r"^Name=can0$", NETWORK.read_text(), re.M)
    assert re.search(r"^BitRate=500000$", NETWORK.read_text(), re.M)
    # and the serial name it waits for is the one the udev rule makes
    assert 'SYMLINK+="dynamixel"' in RULES.read_text()


def test_udev_rules_are_well_formed():
    for line in RULES.read_text().splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        pairs = [p.strip() for p in line.split(",")]
        for p in pairs:
            assert re.fullmatch(r'[A-Za-z_{}\-/]+(==|!=|\+=|=)"[^"]*"', p), f"bad udev key in: {p!r}"
    assert 'ATTRS{idVendor}=="8086"' in RULES.read_text(), "the RealSense (Intel, 8086) rule is missing"


def _verify_with_dropin(tmp_path: Path, dropin_text: str) -> list[str]:
    exe = str(fetchd_entry_point())
    (tmp_path / "fetchd.service").write_text(SERVICE.read_text().replace(INSTALLED_EXEC, exe))
    shutil.copy(SOCKET, tmp_path / "fetchd.socket")
    (tmp_path / "fetchd.service.d").mkdir()
    (tmp_path / "fetchd.service.d" / "robot.conf").write_text(dropin_text.replace(INSTALLED_EXEC, exe))
    proc = subprocess.run(["systemd-analyze", "verify", "--man=no", "fetchd.service", "fetchd.socket"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "SYSTEMD_LOG_COLOR": "0", "SYSTEMD_PAGER": ""})
    assert proc.returncode == 0, proc.stderr
    return [line for line in (proc.stdout + proc.stderr).splitlines() if "fetchd" in line]


@pytest.mark.systemd
@needs_analyze
def test_dropin_passes_systemd_analyze_verify(tmp_path):
    assert _verify_with_dropin(tmp_path, DROPIN.read_text()) == []


@pytest.mark.systemd
@needs_analyze
def test_verify_reads_the_dropin(tmp_path):
    """The check above means something only if verify really reads the drop-in beside the unit."""
    broken = DROPIN.read_text().replace("TimeoutStopSec=5", "TimeoutStopSec=5\nTimeoutStopScc=5")
    assert any("TimeoutStopScc" in d for d in _verify_with_dropin(tmp_path, broken))
