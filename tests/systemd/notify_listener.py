"""A stand-in for systemd's notify socket, for tests.

``NotifyListener`` binds an AF_UNIX datagram socket (a path in a short temp
directory under /tmp, or an abstract name), gives the environment a process
under test needs to find it (``NOTIFY_SOCKET``, optionally ``WATCHDOG_USEC``),
and collects what arrives, with the sender's pid from SCM_CREDENTIALS, exactly
as systemd sees it (that is how ``NotifyAccess=main`` is enforced, so a test can
check that messages come from the main process).

Waiting is event-driven: :meth:`NotifyListener.wait_for` blocks in select() on
the socket until a matching message arrives or the timeout passes; it never
sleeps and polls.

    with NotifyListener() as nl:
        proc = subprocess.Popen([...], env=nl.env(WATCHDOG_USEC="2000000"))
        ready = nl.wait_for("READY=1", timeout=10)
        nl.wait_for("WATCHDOG=1", timeout=5)       # only messages after READY
        proc.send_signal(signal.SIGTERM)
        nl.wait_for("STOPPING=1", timeout=5)
        assert ready.pid == proc.pid

Not thread-safe: one thread reads the listener. (The directory is under /tmp
because pytest's tmp_path can exceed the 108-byte AF_UNIX path limit.)
"""

from __future__ import annotations

import os
import select
import shutil
import socket
import struct
import tempfile
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping

_UCRED = struct.Struct("iII")  # struct ucred: pid_t pid; uid_t uid; gid_t gid
_BUFSIZE = 65536


@dataclass(frozen=True)
class Message:
    """One datagram: its assignments in order, the raw bytes and the sender's credentials."""

    raw: bytes
    fields: dict[str, str] = field(default_factory=dict)
    pid: int | None = None
    uid: int | None = None
    gid: int | None = None
    received_at: float = 0.0  # time.monotonic() at receipt

    def has(self, assignment: str) -> bool:
        """True when the message contains ``KEY=VALUE`` exactly (e.g. ``"READY=1"``)."""
        key, sep, value = assignment.partition("=")
        return bool(sep) and self.fields.get(key) == value

    def __getitem__(self, key: str) -> str:
        return self.fields[key]

    def get(self, key: str, default: str | None = None) -> str | None:
        return self.fields.get(key, default)


def parse(raw: bytes) -> dict[str, str]:
    """The assignments of an sd_notify datagram (later keys win, like systemd)."""
    out: dict[str, str] = {}
    for line in raw.decode("utf-8", "replace").split("\n"):
        key, sep, value = line.partition("=")
        if sep and key:
            out[key] = value
    return out


Predicate = Callable[[Message], bool] | str


class NotifyListener:
    """Context manager: a bound notify socket plus the messages received on it."""

    def __init__(self, abstract: bool = False) -> None:
        self.abstract = abstract
        self.messages: list[Message] = []
        self._cursor = 0
        self._dir: str | None = None
        self._sock: socket.socket | None = None
        self.address: str = ""  # the NOTIFY_SOCKET value

    def __enter__(self) -> "NotifyListener":
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
        try:
            if self.abstract:
                name = f"fetchd-test-notify-{os.getpid()}-{os.urandom(6).hex()}"
                sock.bind("\0" + name)
                self.address = "@" + name
            else:
                self._dir = tempfile.mkdtemp(prefix="fdn-", dir="/tmp")
                path = os.path.join(self._dir, "notify")
                sock.bind(path)
                self.address = path
            # Ask the kernel to attach the sender's credentials, as systemd does.
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_PASSCRED, 1)
        except BaseException:
            sock.close()
            self._cleanup_dir()
            raise
        self._sock = sock
        return self

    def __exit__(self, *exc: object) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        self._cleanup_dir()

    def _cleanup_dir(self) -> None:
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None

    def env(self, base: Mapping[str, str] | None = None, **extra: str) -> dict[str, str]:
        """A copy of ``base`` (default ``os.environ``) with NOTIFY_SOCKET and ``extra`` set."""
        out = dict(os.environ if base is None else base)
        out["NOTIFY_SOCKET"] = self.address
        out.update(extra)
        return out

    # -- receiving --------------------------------------------------------------------------

    def _receive(self, timeout: float | None) -> Message | None:
        """One message, waiting up to ``timeout`` seconds (None: forever); None on timeout."""
        if self._sock is None:
            raise RuntimeError("NotifyListener is not open (use it as a context manager)")
        readable, _, _ = select.select([self._sock], [], [], timeout)
        if not readable:
            return None
        raw, ancdata, _flags, _addr = self._sock.recvmsg(_BUFSIZE, socket.CMSG_SPACE(_UCRED.size))
        pid = uid = gid = None
        for level, kind, data in ancdata:
            if level == socket.SOL_SOCKET and kind == socket.SCM_CREDENTIALS:
                pid, uid, gid = _UCRED.unpack(data[:_UCRED.size])
        msg = Message(raw=raw, fields=parse(raw), pid=pid, uid=uid, gid=gid,
                      received_at=time.monotonic())
        self.messages.append(msg)
        return msg

    def drain(self) -> list[Message]:
        """Collect whatever is already queued without waiting; returns the new messages."""
        new = []
        while (msg := self._receive(0)) is not None:
            new.append(msg)
        return new

    def wait_for(self, predicate: Predicate, timeout: float = 5.0) -> Message:
        """The first message after the previous match that satisfies ``predicate``.

        ``predicate`` is a function of a :class:`Message` or a ``"KEY=VALUE"``
        string. Messages already received are searched first, then new ones are
        awaited until ``timeout`` seconds have passed, when TimeoutError is
        raised listing everything received. Each match moves a cursor past it,
        so successive calls assert an order (READY, then WATCHDOG, then
        STOPPING).
        """
        check = (lambda m: m.has(predicate)) if isinstance(predicate, str) else predicate
        deadline = time.monotonic() + timeout
        while True:
            while self._cursor < len(self.messages):
                msg = self.messages[self._cursor]
                self._cursor += 1
                if check(msg):
                    return msg
            remaining = deadline - time.monotonic()
            if remaining <= 0 or self._receive(remaining) is None:
                received = [m.raw for m in self.messages]
                raise TimeoutError(f"no notify message matching {predicate!r} within {timeout} s "
                                   f"on {self.address}; received: {received}")

    def assert_none(self, predicate: Predicate) -> None:
        """Fail if any message received so far (after draining the queue) matches."""
        self.drain()
        check = (lambda m: m.has(predicate)) if isinstance(predicate, str) else predicate
        bad = [m.raw for m in self.messages if check(m)]
        if bad:
            raise AssertionError(f"unexpected notify messages matching {predicate!r}: {bad}")

    def count(self, predicate: Predicate) -> int:
        """How many messages received so far (after draining the queue) match."""
        self.drain()
        check = (lambda m: m.has(predicate)) if isinstance(predicate, str) else predicate
        return sum(1 for m in self.messages if check(m))
