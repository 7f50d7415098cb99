"""sd_notify, the watchdog environment and socket activation, against real sockets.

The notify tests read what a Notifier sends on a datagram socket bound the way
systemd binds its own (path and abstract). The socket-activation tests do what
systemd does: a tiny launcher places listening sockets at fd 3, 4, ..., sets
LISTEN_FDS / LISTEN_PID to its own pid and execs the program, so
``listen_fds`` sees a genuinely inherited descriptor.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

import pytest

from fetchd.daemon.systemd import (Notifier, SystemdError, activation_socket, listen_fds,
                                   listen_fds_with_names, running_under_systemd,
                                   watchdog_interval)
from notify_listener import NotifyListener


# -- sd_notify -------------------------------------------------------------------------------


@pytest.mark.parametrize("abstract", [False, True], ids=["path", "abstract"])
def test_notifier_sends_each_message(abstract):
    with NotifyListener(abstract=abstract) as nl:
        assert nl.address.startswith("@" if abstract else "/tmp/")
        with Notifier.from_environ(nl.env()) as n:
            assert n.enabled and n.address == nl.address
            assert n.ready("drivers open, loop running")
            assert n.status("IDLE")
            assert n.watchdog()
            assert n.stopping("shutting down")

        ready = nl.wait_for("READY=1", timeout=5)
        assert ready.fields == {"READY": "1", "STATUS": "drivers open, loop running"}
        assert ready.raw == b"READY=1\nSTATUS=drivers open, loop running"
        assert ready.pid == os.getpid()  # what NotifyAccess=main checks
        assert nl.wait_for("STATUS=IDLE", timeout=5).fields == {"STATUS": "IDLE"}
        assert nl.wait_for("WATCHDOG=1", timeout=5).raw == b"WATCHDOG=1"
        assert nl.wait_for("STOPPING=1", timeout=5).fields["STATUS"] == "shutting down"
        assert [m.raw.split(b"\n")[0] for m in nl.messages] == [
            b"READY=1", b"STATUS=IDLE", b"WATCHDOG=1", b"STOPPING=1"]


def test_ready_without_status_and_extend_timeout():
    with NotifyListener() as nl, Notifier(nl.address) as n:
        n.ready()
        n.extend_timeout(12.5)
        assert nl.wait_for("READY=1").raw == b"READY=1"
        assert nl.wait_for(lambda m: "EXTEND_TIMEOUT_USEC" in m.fields)["EXTEND_TIMEOUT_USEC"] \
            == "12500000"
        with pytest.raises(ValueError, match="seconds must be > 0"):
            n.extend_timeout(0)


def test_status_cannot_inject_assignments():
    """A state text with a newline must not become a second assignment such as READY=1."""
    with NotifyListener() as nl, Notifier(nl.address) as n:
        n.status("EXPLORING\nREADY=1")
        msg = nl.wait_for(lambda m: "STATUS" in m.fields)
        assert msg.fields == {"STATUS": "EXPLORING READY=1"}
        with pytest.raises(ValueError, match="one 'KEY=VALUE' line"):
            n.notify("READY=1\nSTATUS=x")
        with pytest.raises(ValueError, match="KEY=VALUE"):
            n.notify("READY")


def test_disabled_notifier_does_nothing(monkeypatch):
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    with NotifyListener() as nl:
        n = Notifier.from_environ()
        assert not n.enabled and n.address is None
        assert repr(n) == "Notifier(disabled)"
        assert n.ready("x") is False
        assert n.status("x") is False
        assert n.watchdog() is False
        assert n.stopping() is False
        n.close()
        n.close()  # idempotent
        assert nl.count(lambda m: True) == 0
    assert not Notifier.from_environ({"NOTIFY_SOCKET": ""}).enabled


def test_from_environ_unset_removes_variable():
    with NotifyListener() as nl:
        env = nl.env()
        n = Notifier.from_environ(env, unset=True)
        assert n.enabled and "NOTIFY_SOCKET" not in env
        assert not Notifier.from_environ(env).enabled  # a child would see nothing
        n.ready()
        nl.wait_for("READY=1")
        n.close()
        assert not n.enabled and n.ready() is False


@pytest.mark.parametrize("value,match", [
    ("run/systemd/notify", "absolute path or an abstract name"),
    ("vsock:2:1234", "AF_UNIX only"),
    ("@", "names no abstract socket"),
    ("/" + "x" * 120, "longer than an AF_UNIX address"),
])
def test_bad_notify_socket_is_a_clear_error(value, match):
    with pytest.raises(SystemdError, match=match):
        Notifier.from_environ({"NOTIFY_SOCKET": value})


def test_send_failure_is_logged_once_not_raised(caplog):
    with tempfile.TemporaryDirectory(dir="/tmp") as d:
        n = Notifier(os.path.join(d, "nobody-listens"))
        with caplog.at_level(logging.DEBUG, logger="fetchd.daemon.systemd"):
            assert n.ready() is False
            assert n.watchdog() is False
        n.close()
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "READY=1" in warnings[0].getMessage()
    assert "further failures are logged at DEBUG" in warnings[0].getMessage()
    assert any(r.levelno == logging.DEBUG and "WATCHDOG=1" in r.getMessage()
               for r in caplog.records)


def test_watchdog_never_blocks_when_systemd_is_not_reading():
    """The loop thread's ping must not stall even if the receiver's queue is full."""
    with NotifyListener() as nl, Notifier(nl.address) as n:
        sent = 0
        t0 = time.monotonic()
        while n.watchdog():  # the kernel's per-socket datagram queue is small (max_dgram_qlen)
            sent += 1
            assert sent < 100_000, "the receive queue never filled"
        assert time.monotonic() - t0 < 1.0
        assert sent > 0
        # A blocking message waits at most its bounded timeout, then gives up.
        t0 = time.monotonic()
        assert n.stopping() is False
        assert time.monotonic() - t0 < 2.0
        # Once systemd reads again, notifications flow.
        assert len(nl.drain()) == sent
        assert n.ready()
        nl.wait_for("READY=1")


# A daemon's notify life cycle in a separate process, the way the end-to-end test
# uses the listener: READY, watchdog pings at half WATCHDOG_USEC, STOPPING on SIGTERM.
NOTIFYING_CHILD = r"""
import os, signal
from fetchd.daemon.systemd import Notifier, watchdog_interval
signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
n = Notifier.from_environ(unset=True)
interval = watchdog_interval(unset=True)
assert "NOTIFY_SOCKET" not in os.environ and "WATCHDOG_USEC" not in os.environ
n.ready("ping every %.2f s" % (interval / 2))
n.watchdog()
signal.sigwait({signal.SIGTERM})
n.stopping()
"""


def test_child_process_life_cycle_and_credentials():
    with NotifyListener() as nl:
        proc = subprocess.Popen([sys.executable, "-c", NOTIFYING_CHILD],
                                env=nl.env(WATCHDOG_USEC="2000000"), stderr=subprocess.PIPE)
        try:
            ready = nl.wait_for("READY=1", timeout=30)
            assert ready["STATUS"] == "ping every 1.00 s"
            assert ready.pid == proc.pid and ready.uid == os.getuid()
            assert nl.wait_for("WATCHDOG=1", timeout=10).pid == proc.pid
            nl.assert_none("STOPPING=1")
            proc.send_signal(signal.SIGTERM)
            assert nl.wait_for("STOPPING=1", timeout=10).pid == proc.pid
            assert proc.wait(timeout=10) == 0, proc.stderr.read()
            assert nl.count("READY=1") == 1
        finally:
            proc.kill()
            proc.wait()


def test_wait_for_times_out_with_what_it_saw():
    with NotifyListener() as nl, Notifier(nl.address) as n:
        n.status("IDLE")
        t0 = time.monotonic()
        with pytest.raises(TimeoutError, match=r"READY=1.*received: \[b'STATUS=IDLE'\]"):
            nl.wait_for("READY=1", timeout=0.2)
        assert 0.2 <= time.monotonic() - t0 < 5


# -- watchdog environment ---------------------------------------------------------------------


@pytest.mark.parametrize("env,expected", [
    ({}, None),
    ({"WATCHDOG_USEC": ""}, None),
    ({"WATCHDOG_USEC": "2000000"}, 2.0),
    ({"WATCHDOG_USEC": "500"}, 0.0005),
    ({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "SELF"}, 2.0),
    ({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "OTHER"}, None),
    ({"WATCHDOG_PID": "SELF"}, None),
])
def test_watchdog_interval(env, expected):
    pid = os.getpid()
    env = {k: str(pid) if v == "SELF" else str(pid + 1) if v == "OTHER" else v
           for k, v in env.items()}
    assert watchdog_interval(env) == expected


@pytest.mark.parametrize("env,bad", [
    ({"WATCHDOG_USEC": "2s"}, "WATCHDOG_USEC='2s'"),
    ({"WATCHDOG_USEC": "0"}, "WATCHDOG_USEC='0'"),
    ({"WATCHDOG_USEC": "-5"}, "WATCHDOG_USEC='-5'"),
    ({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "me"}, "WATCHDOG_PID='me'"),
])
def test_watchdog_interval_rejects_garbage(env, bad):
    with pytest.raises(SystemdError, match=f"{bad} is not a positive integer"):
        watchdog_interval(env)


def test_watchdog_interval_pid_argument_and_unset():
    env = {"WATCHDOG_USEC": "3000000", "WATCHDOG_PID": "4242"}
    assert watchdog_interval(dict(env), pid=4242) == 3.0
    assert watchdog_interval(dict(env), pid=4243) is None
    assert watchdog_interval(env, pid=4242, unset=True) == 3.0
    assert env == {}


# -- socket activation, in process (environment rules only) ------------------------------------


def test_listen_fds_nothing_passed():
    assert listen_fds(environ={}) == []
    env = {"LISTEN_PID": str(os.getpid()), "LISTEN_FDS": "0", "LISTEN_FDNAMES": ""}
    assert listen_fds(environ=env) == []
    assert env == {}, "the variables are removed so children do not inherit them"


def test_listen_fds_for_another_process_is_ignored_and_unset():
    env = {"LISTEN_PID": str(os.getpid() + 1), "LISTEN_FDS": "1"}
    assert listen_fds(environ=env) == []
    assert env == {}
    env = {"LISTEN_PID": "7", "LISTEN_FDS": "1"}
    assert listen_fds(environ=env, unset=False) == [] and env["LISTEN_PID"] == "7"


@pytest.mark.parametrize("env,match", [
    ({"LISTEN_PID": "abc", "LISTEN_FDS": "1"}, "LISTEN_PID='abc' is not a positive integer"),
    ({"LISTEN_PID": "SELF", "LISTEN_FDS": "one"}, "LISTEN_FDS='one' is not a non-negative"),
    ({"LISTEN_PID": "SELF", "LISTEN_FDS": "2", "LISTEN_FDNAMES": "a"},
     "names 1 descriptors but LISTEN_FDS=2"),
])
def test_listen_fds_malformed_environment(env, match):
    env = {k: str(os.getpid()) if v == "SELF" else v for k, v in env.items()}
    with pytest.raises(SystemdError, match=match):
        listen_fds(environ=env)


# -- socket activation with real inherited descriptors -----------------------------------------

# What systemd does between fork and exec: put the sockets at fd 3, 4, ...,
# announce them, with LISTEN_PID = the pid that will run the program (exec keeps
# it), and exec. "other" announces them for a different pid.
LAUNCHER = r"""
import fcntl, os, sys
fds, whose, code = [int(x) for x in sys.argv[1].split(",") if x], sys.argv[2], sys.argv[3]
high = [fcntl.fcntl(fd, fcntl.F_DUPFD, 100) for fd in fds]  # out of the way of 3, 4, ...
for i, fd in enumerate(high):
    os.dup2(fd, 3 + i)  # the copy at 3 + i is inheritable, like systemd's
    os.close(fd)
os.environ["LISTEN_FDS"] = str(int(sys.argv[4]) if len(sys.argv) > 4 else len(fds))
os.environ["LISTEN_PID"] = str(os.getpid() if whose == "self" else os.getppid())
os.execv(sys.executable, [sys.executable, "-c", code])
"""

# The "daemon": takes the passed socket(s), reports what it saw, serves one client.
CHILD = r"""
import json, os, sys
from fetchd.daemon.systemd import listen_fds_with_names, SystemdError
try:
    socks = listen_fds_with_names()
except SystemdError as exc:
    print(json.dumps({"error": str(exc)}), flush=True)
    sys.exit(3)
print(json.dumps({
    "names": [n for n, _ in socks],
    "fds": [s.fileno() for _, s in socks],
    "inheritable": [s.get_inheritable() for _, s in socks],
    "env_left": sorted(k for k in os.environ if k.startswith("LISTEN_")),
}), flush=True)
if socks:
    conn, _ = socks[0][1].accept()
    conn.sendall(b"hello from pid %d\n" % os.getpid())
    conn.close()
"""


@pytest.fixture
def sockdir():
    with tempfile.TemporaryDirectory(prefix="fdl-", dir="/tmp") as d:
        yield d


def _unix_listener(path: str) -> socket.socket:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(path)
    s.listen(4)
    return s


def _launch(socks, whose="self", code=CHILD, env_extra=None, announce=None):
    fds = [s.fileno() for s in socks]
    env = {k: v for k, v in os.environ.items() if not k.startswith("LISTEN_")}
    env.update(env_extra or {})
    argv = [sys.executable, "-c", LAUNCHER, ",".join(map(str, fds)), whose, code]
    if announce is not None:
        argv.append(str(announce))
    return subprocess.Popen(argv, env=env, pass_fds=fds, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _report(proc) -> dict:
    line = proc.stdout.readline()
    if not line:
        proc.wait(timeout=10)
        raise AssertionError(f"child printed nothing; stderr:\n{proc.stderr.read()}")
    return json.loads(line)


def test_listen_fds_accepts_on_inherited_socket(sockdir):
    path = os.path.join(sockdir, "api.sock")
    with _unix_listener(path) as listener:
        proc = _launch([listener], env_extra={"LISTEN_FDNAMES": "fetchd.socket"})
        try:
            report = _report(proc)
            assert report == {"names": ["fetchd.socket"], "fds": [3], "inheritable": [False],
                              "env_left": []}
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as c:
                c.settimeout(10)
                c.connect(path)
                greeting = c.makefile("rb").readline()
            assert greeting == b"hello from pid %d\n" % proc.pid
            assert proc.wait(timeout=10) == 0
        finally:
            proc.kill()
            proc.wait()


def test_listen_fds_default_names_and_several_sockets(sockdir):
    with _unix_listener(os.path.join(sockdir, "a")) as a, \
            _unix_listener(os.path.join(sockdir, "b")) as b:
        code = CHILD.replace("if socks:", "if False:")
        proc = _launch([a, b], code=code)
        report = _report(proc)
        assert proc.wait(timeout=10) == 0
    assert report["names"] == ["unknown", "unknown"] and report["fds"] == [3, 4]


def test_listen_fds_for_wrong_pid_is_ignored(sockdir):
    path = os.path.join(sockdir, "api.sock")
    with _unix_listener(path) as listener:
        proc = _launch([listener], whose="other")
        report = _report(proc)
        assert proc.wait(timeout=10) == 0
    assert report == {"names": [], "fds": [], "inheritable": [], "env_left": []}


def _error_of(socks, announce=None) -> str:
    proc = _launch(socks, announce=announce)
    report = _report(proc)
    assert proc.wait(timeout=10) == 3, report
    return report["error"]


def test_listen_fds_rejects_a_datagram_socket(sockdir):
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
        s.bind(os.path.join(sockdir, "dgram"))
        err = _error_of([s])
    assert "passed fd 3 (unknown) is a SOCK_DGRAM socket, expected SOCK_STREAM" in err


def test_listen_fds_rejects_a_connected_socket():
    a, b = socket.socketpair()
    with a, b:
        err = _error_of([a])
    assert "passed fd 3 (unknown) is not a listening socket" in err and "Accept=no" in err


def test_listen_fds_rejects_a_tcp_socket():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        err = _error_of([s])
    assert "is an AF_INET socket, expected AF_UNIX" in err


def test_listen_fds_rejects_a_file(sockdir):
    with open(os.path.join(sockdir, "f"), "w") as f:
        err = _error_of([f])
    assert err == "passed fd 3 (unknown) is not a socket"


def test_listen_fds_missing_descriptor(sockdir):
    with _unix_listener(os.path.join(sockdir, "a")) as a:
        err = _error_of([a], announce=2)
    assert err.startswith("LISTEN_FDS=2 but fd 4 is not open")


ACTIVATION_CHILD = r"""
import json
from fetchd.daemon.systemd import activation_socket, SystemdError
try:
    s = activation_socket()
    print(json.dumps({"fd": None if s is None else s.fileno()}), flush=True)
except SystemdError as exc:
    print(json.dumps({"error": str(exc)}), flush=True)
"""


def test_activation_socket_one_none_or_too_many(sockdir):
    with _unix_listener(os.path.join(sockdir, "a")) as a, \
            _unix_listener(os.path.join(sockdir, "b")) as b:
        results = []
        for socks in ([a], [], [a, b]):
            proc = _launch(socks, code=ACTIVATION_CHILD,
                           env_extra={"LISTEN_FDNAMES": ":".join(["fetchd.socket"] * len(socks))})
            results.append(_report(proc))
            assert proc.wait(timeout=10) == 0
    assert results[0] == {"fd": 3}
    assert results[1] == {"fd": None}
    assert "systemd passed 2 sockets (fetchd.socket, fetchd.socket)" in results[2]["error"]


def test_activation_socket_in_process_without_systemd():
    assert activation_socket(environ={}) is None


# -- environment detection -------------------------------------------------------------------------


@pytest.mark.parametrize("env,expected", [
    ({}, False),
    ({"INVOCATION_ID": "0123456789abcdef0123456789abcdef"}, True),
    ({"JOURNAL_STREAM": "8:12345"}, True),
    ({"INVOCATION_ID": ""}, False),
    ({"NOTIFY_SOCKET": "/run/systemd/notify"}, False),
])
def test_running_under_systemd(env, expected):
    assert running_under_systemd(env) is expected
