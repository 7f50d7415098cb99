"""A scenario's connection to the daemon: never shared unguarded between threads.

The bug these pin down: a fault scenario's motion thread asked for the truth
on the scenario's own connection while the main thread waited for sim time on
it. The client is one socket and one read buffer; each thread read the
other's reply, skipped it as "a reply to something else", and one of them
waited out its whole timeout -- which looked like the hil daemon's socket no
longer answering (status unanswered for 180 s).
"""

from __future__ import annotations

import json
import socket
import threading

from fetchd.daemon.client import RpcClient
from fetchd.hil import scenarios
from fetchd.hil.scenarios import HilSession

CALLS_PER_THREAD = 200


class _PairedServer:
    """The daemon's side of a socketpair: answers every request in order, echoing its id."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        buf = b""
        while True:
            chunk = self.sock.recv(65536)
            if not chunk:
                return
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                req = json.loads(line)
                reply = {"jsonrpc": "2.0", "id": req["id"], "result": {"echo": req["params"]}}
                self.sock.sendall(json.dumps(reply).encode() + b"\n")


def test_calls_from_two_threads_on_one_session_each_get_their_own_reply():
    ours, theirs = socket.socketpair()
    server = _PairedServer(theirs)
    session = HilSession(RpcClient(ours, "socketpair", timeout=5.0), {})
    results: dict[str, list] = {"a": [], "b": []}
    errors: list[BaseException] = []

    def caller(name: str) -> None:
        try:
            for k in range(CALLS_PER_THREAD):
                results[name].append(session.call("echo", {"who": name, "k": k})["echo"])
        except BaseException as exc:        # a lost reply shows as a TimeoutError here
            errors.append(exc)

    threads = [threading.Thread(target=caller, args=(n,)) for n in results]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60.0)
    ours.close()
    server.thread.join(timeout=5.0)
    assert not errors, errors[:1]
    for name, got in results.items():
        assert got == [{"who": name, "k": k} for k in range(CALLS_PER_THREAD)]


class _RecordingSession:
    """Stands in for a HilSession: which thread used it, and for what."""

    def __init__(self) -> None:
        self.threads: list[tuple[str, str]] = []
        self.socket_path = "/nonexistent/fetchd.sock"
        self.config = {}

    def homeward(self) -> float:
        self.threads.append(("homeward", threading.current_thread().name))
        return -1.0

    def call(self, method, params=None):
        self.threads.append((method, threading.current_thread().name))
        raise AssertionError("the motion thread must not call on the scenario's own connection")


def test_the_fault_scenarios_motion_finds_its_way_on_the_callers_thread():
    s = _RecordingSession()
    drive = scenarios._drive_straight(s)
    assert s.threads == [("homeward", threading.current_thread().name)]
    stop = threading.Event()
    stop.set()                                  # a motion thread stopped at once: no further calls
    worker = threading.Thread(target=drive, args=(stop,), name="motion")
    worker.start()
    worker.join(timeout=5.0)
    assert not worker.is_alive()
    assert [name for _, name in s.threads] == [threading.current_thread().name]
