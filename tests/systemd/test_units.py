"""The systemd units: verified by systemd itself, and holding the keys fetchd relies on.

``systemd-analyze verify`` refuses a unit whose ExecStart binary does not exist,
and the unit names the installed path (/usr/local/bin/fetchd). So the check runs
on a temporary copy whose ExecStart points at this checkout's real ``fetchd``
entry point (the one in the virtual environment), with every other line
untouched. verify only *warns* about unknown keys and bad values and still
exits 0, so the test fails on any diagnostic that names a fetchd unit too.
"""

from __future__ import annotations

import configparser
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fetchd.config import SCHEMA

ROOT = Path(__file__).resolve().parents[2]
UNITS = ROOT / "systemd"
SERVICE = UNITS / "fetchd.service"
SOCKET = UNITS / "fetchd.socket"
INSTALLED_EXEC = "/usr/local/bin/fetchd"


def parse_unit(path: Path) -> configparser.ConfigParser:
    """A unit file as configparser sees it (repeated keys: the last wins; see ``values``)."""
    cp = configparser.ConfigParser(strict=False, interpolation=None, delimiters=("=",),
                                   comment_prefixes=("#", ";"), empty_lines_in_values=False)
    cp.optionxform = str  # systemd keys are case-sensitive
    cp.read(path, encoding="utf-8")
    return cp


def values(path: Path, section: str, key: str) -> list[str]:
    """Every value of a key that may repeat (DeviceAllow=, Environment=, ...)."""
    out, current = [], None
    for raw in path.read_text(encoding="utf-8").splitlines():
        line = raw.strip()
        if line.startswith("[") and line.endswith("]"):
            current = line[1:-1]
        elif current == section and "=" in line and not line.startswith(("#", ";")):
            k, _, v = line.partition("=")
            if k.strip() == key:
                out.append(v.strip())
    return out


def fetchd_entry_point() -> Path:
    exe = Path(sys.executable).parent / "fetchd"
    if not exe.exists():
        found = shutil.which("fetchd")
        if not found:
            pytest.fail("the fetchd console script is not installed (pip install -e .)")
        exe = Path(found)
    return exe


def verify_copy(tmp_path: Path, service_text: str | None = None) -> tuple[int, list[str]]:
    """Run systemd-analyze verify on copies of both units; return (exit code, fetchd diagnostics)."""
    text = SERVICE.read_text(encoding="utf-8") if service_text is None else service_text
    exec_line = re.compile(r"^ExecStart=" + re.escape(INSTALLED_EXEC) + r"(?= |$)", re.M)
    assert exec_line.search(text), f"ExecStart must start with {INSTALLED_EXEC}"
    text = exec_line.sub("ExecStart=" + str(fetchd_entry_point()), text)
    (tmp_path / "fetchd.service").write_text(text, encoding="utf-8")
    shutil.copy(SOCKET, tmp_path / "fetchd.socket")
    proc = subprocess.run(
        ["systemd-analyze", "verify", "--man=no",
         str(tmp_path / "fetchd.service"), str(tmp_path / "fetchd.socket")],
        capture_output=True, text=True, timeout=120,
        env={**os.environ, "SYSTEMD_LOG_COLOR": "0", "SYSTEMD_PAGER": ""})
    diagnostics = [line for line in (proc.stdout + proc.stderr).splitlines()
                   if "fetchd" in line]
    return proc.returncode, diagnostics


needs_analyze = pytest.mark.skipif(shutil.which("systemd-analyze") is None,
                                   reason="systemd-analyze not found (apt-get install systemd)")


@pytest.mark.systemd
@needs_analyze
def test_systemd_analyze_verify_passes(tmp_path):
    rc, diagnostics = verify_copy(tmp_path)
    assert rc == 0 and diagnostics == [], "\n".join(diagnostics)


@pytest.mark.systemd
@needs_analyze
def test_verify_check_catches_a_bad_key(tmp_path):
    """The check above is only worth something if it sees what verify merely warns about."""
    broken = SERVICE.read_text(encoding="utf-8").replace(
        "NoNewPrivileges=yes", "NoNewPrivileges=yes\nProtectSystm=strict")
    _, diagnostics = verify_copy(tmp_path, broken)
    assert any("ProtectSystm" in d for d in diagnostics), diagnostics


def test_service_keys():
    s = parse_unit(SERVICE)
    unit, svc = s["Unit"], s["Service"]
    assert "fetchd.socket" in unit["Requires"].split()
    assert "fetchd.socket" in unit["After"].split()
    expected = {
        "Type": "notify", "NotifyAccess": "main", "WatchdogSec": "2",
        "ExecStart": f"{INSTALLED_EXEC} run --config /etc/fetchd/fetchd.toml",
        "Restart": "on-failure", "TimeoutStopSec": "5", "KillSignal": "SIGTERM",
        "User": "fetchd", "Group": "fetchd",
        "NoNewPrivileges": "yes", "ProtectSystem": "strict", "ProtectHome": "yes",
        "PrivateTmp": "yes", "RuntimeDirectory": "fetchd", "RuntimeDirectoryMode": "0750",
        "RuntimeDirectoryPreserve": "yes",
        "StateDirectory": "fetchd", "ConfigurationDirectory": "fetchd",
        "DevicePolicy": "closed", "CapabilityBoundingSet": "", "AmbientCapabilities": "",
    }
    assert {k: svc.get(k) for k in expected} == expected
    assert s["Install"]["WantedBy"] == "multi-user.target" and s["Install"]["Also"] == "fetchd.socket"
    assert set(svc["SupplementaryGroups"].split()) == {"dialout", "video", "plugdev"}
    assert set(svc["RestrictAddressFamilies"].split()) == {"AF_UNIX", "AF_CAN", "AF_NETLINK"}
    assert "PYTHONUNBUFFERED=1" in " ".join(values(SERVICE, "Service", "Environment")).split()
    allowed = {v.split()[0] for v in values(SERVICE, "Service", "DeviceAllow")}
    assert {"char-ttyUSB", "char-ttyACM", "char-video4linux", "char-usb_device"} <= allowed
    assert all(v.split()[1] in ("r", "rw") for v in values(SERVICE, "Service", "DeviceAllow")), \
        "no device needs mknod (m)"


def test_watchdog_fits_the_daemon():
    """fetchd pings at half WatchdogSec and must exit on SIGTERM within 2 s, inside TimeoutStopSec."""
    svc = parse_unit(SERVICE)["Service"]
    assert float(svc["WatchdogSec"]) / 2 >= 0.5, "a ping every < 0.5 s is needlessly chatty"
    assert float(svc["TimeoutStopSec"]) > 2


def test_socket_keys():
    s = parse_unit(SOCKET)
    sock = s["Socket"]
    assert sock["ListenStream"] == SCHEMA["daemon"]["socket"].default, \
        "the socket unit and the daemon's default socket path must agree"
    assert {k: sock.get(k) for k in ("SocketMode", "SocketUser", "SocketGroup", "DirectoryMode")} \
        == {"SocketMode": "0660", "SocketUser": "fetchd", "SocketGroup": "fetchd",
            "DirectoryMode": "0750"}
    assert sock.get("Accept", "no") == "no", "fetchd serves one listening socket (Accept=no)"
    assert s["Install"]["WantedBy"] == "sockets.target"
    # The runtime directory of the service is the socket's directory: it must survive a stop.
    assert os.path.dirname(sock["ListenStream"]) == \
        "/run/" + parse_unit(SERVICE)["Service"]["RuntimeDirectory"]


@pytest.mark.systemd
@pytest.mark.skipif(shutil.which("systemd-sysusers") is None or
                    shutil.which("systemd-tmpfiles") is None,
                    reason="systemd-sysusers / systemd-tmpfiles not found (apt-get install systemd)")
def test_sysusers_and_tmpfiles_in_a_scratch_root(tmp_path):
    """Installed as the README says, into an empty root: the user, its groups, /run/fetchd."""
    (tmp_path / "etc/sysusers.d").mkdir(parents=True)
    (tmp_path / "etc/tmpfiles.d").mkdir(parents=True)
    shutil.copy(UNITS / "fetchd.sysusers", tmp_path / "etc/sysusers.d/fetchd.conf")
    shutil.copy(UNITS / "fetchd.tmpfiles", tmp_path / "etc/tmpfiles.d/fetchd.conf")
    for cmd in (["systemd-sysusers", f"--root={tmp_path}"],
                ["systemd-tmpfiles", f"--root={tmp_path}", "--create"]):
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, f"{cmd}: {proc.stderr}"

    users = {f[0]: f for f in (line.split(":") for line in
                               (tmp_path / "etc/passwd").read_text().splitlines())}
    groups = {f[0]: f for f in (line.split(":") for line in
                                (tmp_path / "etc/group").read_text().splitlines())}
    user = users["fetchd"]
    assert user[5] == "/var/lib/fetchd" and user[6].endswith("nologin")
    assert groups["fetchd"][2] == user[3], "fetchd's primary group is its own group"
    for g in ("dialout", "video", "plugdev"):
        assert "fetchd" in groups[g][3].split(","), g

    st = (tmp_path / "run/fetchd").stat()
    assert (st.st_uid, st.st_gid) == (int(user[2]), int(user[3]))
    assert st.st_mode & 0o7777 == 0o750
