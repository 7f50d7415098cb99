"""The daemon as a real process: READY/STATUS/WATCHDOG/STOPPING, SIGTERM, socket activation."""

import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from fetchd.daemon.client import connect
from fetchd.daemon.launcher import DaemonProcess, LaunchError


def test_ready_after_drivers_open_and_loop_runs_then_status_and_watchdog():
    with DaemonProcess(["--driver", "fake"], watchdog_usec=400_000) as d:
        assert d.messages and "READY=1" in "\n".join(d.messages)
        with connect(d.socket_path) as c:
            status = c.call("status")
        # READY=1 came only after the drivers were open and the loop had ticked
        assert status["loop"]["ticks"] > 0
        assert all(h["state"] == "ok" for h in status["health"].values())
        d.wait_for(lambda m: "WATCHDOG=1" in m, 5.0)
        assert any(m.startswith("STATUS=") or "\nSTATUS=" in m for m in d.messages)
        assert os.stat(d.socket_path).st_mode & 0o777 == 0o660


def test_sigterm_stops_motion_and_exits_zero_within_two_seconds():
    with DaemonProcess(["--driver", "fake"]) as d:
        with connect(d.socket_path) as c:
            c.call("drive", {"linear": 0.2, "angular": 0.0, "duration": 0.5})
        t0 = time.monotonic()
        code = d.terminate(timeout=5.0)
        elapsed = time.monotonic() - t0
        assert code == 0
        assert elapsed < 2.0
        assert any("STOPPING=1" in m for m in d.messages)
        assert not Path(d.socket_path).exists()


def test_unknown_driver_fails_start_up_without_ready():
    d = DaemonProcess(["--driver", "warp-drive"])
    try:
        with pytest.raises(LaunchError, match="exited with 1"):
            d.start(ready_timeout=30.0)
        assert "unknown driver 'warp-drive'" in d.stderr_tail()
        assert not any("READY=1" in m for m in d.messages)
    finally:
        d.close()


def test_socket_activation_uses_the_passed_socket():
    tmp = Path(tempfile.mkdtemp(prefix="fetchd-act-", dir="/tmp"))
    path = str(tmp / "activated.sock")
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(path)
    listener.listen(8)
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    notify.bind(str(tmp / "notify.sock"))
    fd = listener.fileno()
    # LISTEN_PID must be the daemon's own pid: set it in a shim that then execs (same pid)
    shim = ("import os, sys; os.environ['LISTEN_PID'] = str(os.getpid()); "
            "os.execv(sys.executable, [sys.executable, '-m', 'fetchd', 'run', '--driver', 'fake', "
            "'--socket', '/tmp/fetchd-not-used-when-activated.sock'])")
    env = dict(os.environ, LISTEN_FDS="1", LISTEN_FDNAMES="fetchd.socket",
               NOTIFY_SOCKET=str(tmp / "notify.sock"))

    def to_fd3():
        os.dup2(fd, 3)

    proc = subprocess.Popen([sys.executable, "-c", shim], env=env, close_fds=False,
                            preexec_fn=to_fd3, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        got = b""
        while b"READY=1" not in got:
            r, _, _ = select.select([notify], [], [], 30.0)
            assert r, f"no READY=1 from the activated daemon; stderr: {proc.stderr.read1(4000)!r}"
            got += notify.recv(4096)
        with connect(path) as c:
            assert c.call("status")["state"] in ("idle", "moving")
        assert not Path("/tmp/fetchd-not-used-when-activated.sock").exists()
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
        listener.close()
        notify.close()
