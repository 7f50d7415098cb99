"""Start ``fetchd run`` as a real child process and watch its systemd notifications.

Used by ``fetchd demo``, the process-level tests and the benchmarks. The child
gets its own ``NOTIFY_SOCKET`` (a datagram socket we bind in a private temp
directory), exactly as systemd would provide, so readiness is known from
``READY=1`` rather than by polling the socket, and every notification the
daemon sends (READY, STATUS, WATCHDOG, STOPPING) is recorded for inspection.
"""

from __future__ import annotations

import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable, Sequence

from ..errors import FetchdError


class LaunchError(FetchdError):
    """The child daemon did not come up (its stderr tail is in the message)."""


class DaemonProcess:
    """A ``fetchd run`` child with a private socket and notify socket.

    ``args`` are extra ``fetchd run`` arguments (e.g. ``["--driver", "fake"]``).
    ``watchdog_usec`` sets ``WATCHDOG_USEC``/``WATCHDOG_PID`` like systemd's
    ``WatchdogSec=``.
    """

    def __init__(self, args: Sequence[str] = (), *, config_path: str | None = None,
                 watchdog_usec: int | None = None, env: dict[str, str] | None = None,
                 stderr_path: str | None = None) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="fetchd-", dir="/tmp"))
        self.socket_path = str(self.dir / "fetchd.sock")
        self.notify_path = str(self.dir / "notify.sock")
        self.messages: list[str] = []
        self._args = list(args)
        self._config = config_path
        self._watchdog_usec = watchdog_usec
        self._env = env or {}
        self._stderr_path = stderr_path or str(self.dir / "stderr.log")
        self._notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._notify.bind(self.notify_path)
        self.proc: subprocess.Popen | None = None
        # a reader thread empties the datagram queue at once (its kernel limit is ~10
        # messages), as systemd does, so a chatty daemon never sees "queue full"
        self._cond = threading.Condition()
        self._closing = False
        self._reader = threading.Thread(target=self._read_notifications, daemon=True,
                                        name="fetchd-launcher-notify")
        self._reader.start()

    def _read_notifications(self) -> None:
        while not self._closing:
            try:
                ready, _, _ = select.select([self._notify], [], [], 0.2)
                if not ready:
                    continue
                msg = self._notify.recv(4096).decode(errors="replace")
            except (OSError, ValueError):
                return
            with self._cond:
                self.messages.append(msg)
                self._cond.notify_all()

    def start(self, ready_timeout: float = 60.0) -> "DaemonProcess":
        cmd = [sys.executable, "-m", "fetchd", "run", "--socket", self.socket_path, *self._args]
        if self._config:
            cmd += ["--config", self._config]
        env = dict(os.environ, NOTIFY_SOCKET=self.notify_path, PYTHONUNBUFFERED="1", **self._env)
        for var in ("WATCHDOG_USEC", "WATCHDOG_PID", "LISTEN_FDS", "LISTEN_PID", "LISTEN_FDNAMES"):
            env.pop(var, None)
        if self._watchdog_usec:
            # WATCHDOG_PID is optional in sd_watchdog_enabled(3); without it the timeout
            # applies to whoever reads it, which is the exec'd daemon itself
            env["WATCHDOG_USEC"] = str(self._watchdog_usec)
        self._stderr = open(self._stderr_path, "wb")
        self.proc = subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL,
                                     stdout=self._stderr, stderr=self._stderr)
        try:
            self.wait_for(lambda m: m.startswith("READY=1") or "\nREADY=1" in m, ready_timeout)
        except LaunchError:
            self.kill()
            raise
        return self

    def wait_for(self, predicate: Callable[[str], bool], timeout: float) -> str:
        """Block until a notification satisfying ``predicate`` has arrived; returns it."""
        deadline = time.monotonic() + timeout
        seen = 0
        with self._cond:
            while True:
                for msg in self.messages[seen:]:
                    if predicate(msg):
                        return msg
                seen = len(self.messages)
                if self.proc is not None and self.proc.poll() is not None:
                    raise LaunchError(f"fetchd exited with {self.proc.returncode} before the "
                                      f"expected notification; stderr: {self.stderr_tail()}")
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise LaunchError(f"timed out after {timeout} s waiting for a notification; "
                                      f"got {self.messages[-5:]}; stderr: {self.stderr_tail()}")
                # wake at least every 0.5 s to notice a child that exited without a word
                self._cond.wait(min(remaining, 0.5))

    def _drain(self) -> None:
        """After the child exited: wait until its last datagrams have been read."""
        while select.select([self._notify], [], [], 0)[0]:
            with self._cond:
                self._cond.wait(0.05)

    def stderr_tail(self, n: int = 2000) -> str:
        try:
            return Path(self._stderr_path).read_bytes()[-n:].decode(errors="replace")
        except OSError:
            return ""

    def terminate(self, timeout: float = 10.0) -> int:
        """SIGTERM and wait; returns the exit code (raises LaunchError if it does not exit)."""
        assert self.proc is not None
        self.proc.send_signal(signal.SIGTERM)
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired as exc:
            self.kill()
            raise LaunchError(f"fetchd did not exit within {timeout} s of SIGTERM") from exc
        self._drain()
        return code

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def close(self) -> None:
        self.kill()
        self._closing = True
        self._reader.join(1.0)
        self._notify.close()
        if getattr(self, "_stderr", None):
            self._stderr.close()
        shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self) -> "DaemonProcess":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()
