"""A real daemon in-process (fake drivers, temp socket) and the runner that fuzzes it.

Used by ``test_rpc_surface_fuzz.py`` and ``bench/rpc_fuzz.py``. :class:`Rig`
starts :class:`fetchd.daemon.app.Daemon` with the fake drivers and instruments
it without changing what it does:

- a :class:`Probe` counts, at the source, every motion the daemon accepts from
  RPC (drive commands and joint commands with ``source == "rpc"``, navigation
  jobs started) and every non-zero command that reaches the fake drivers, and
  publishes the counters in ``status`` (``status_extras``), so each status reply
  is an exact snapshot at its place in the request stream;
- a logging handler keeps every ERROR with a traceback (and every ERROR of
  ``fetchd.daemon`` or asyncio, and warnings of ``fetchd.events``);
- a thread drains the systemd notify socket the daemon's Notifier sends to.

:class:`Runner` sends each hypothesis example (a list of cases) down one
connection as a single pipeline, a ``status`` sentinel after every case, and
checks the invariants listed in :meth:`Runner.run`. Between examples it returns
the robot to rest (stop, reset the e-stop, unsubscribe) and waits — on the
loop's tick counter, never a sleep — until the rest is confirmed.
"""

from __future__ import annotations

import collections
import json
import logging
import re
import selectors
import shutil
import socket
import tempfile
import threading
import time
from typing import Any

from fetchd import config as fconfig
from fetchd.daemon.app import Daemon
from fetchd.daemon.systemd import Notifier
from fetchd.events import EVENT_KINDS

import fuzz_surface as fs

#: keep the daemon's own timing checks out of the way of a loaded CI machine
RIG_CONTROL = {"rate_hz": 100.0, "stall_timeout": 2.0, "stale_camera": 5.0, "stale_base": 2.0,
               "stale_head": 2.0, "stale_arm": 2.0, "realtime_priority": 0}
REPLY_TIMEOUT = 30.0


class Probe:
    """Counters of accepted and executed motion; thread-safe, exposed through ``status``."""

    KEYS = ("rpc_drive", "rpc_joints", "nav_starts", "base_moves", "joint_moves", "ticks",
            "state_events")

    def __init__(self, daemon: Daemon) -> None:
        self.c = dict.fromkeys(self.KEYS, 0)
        self.cond = threading.Condition()
        robot, devices = daemon.robot, daemon.drivers.devices
        self._wrap(robot.safety, "submit", lambda r, a, k: self._bump("rpc_drive", r.source == "rpc"))
        self._wrap(robot.joints, "put", lambda r, a, k: self._bump("rpc_joints", r.source == "rpc"))
        self._wrap(devices["base"], "set_velocity",
                   lambda r, a, k: self._bump("base_moves", any(
                       v != 0 for v in (*a[:2], k.get("linear", 0), k.get("angular", 0)))))
        self._wrap(devices["head"], "set_target", lambda r, a, k: self._bump("joint_moves"))
        self._wrap(devices["arm"], "set_joint_targets", lambda r, a, k: self._bump("joint_moves"))
        self._wrap(devices["arm"], "set_gripper", lambda r, a, k: self._bump("joint_moves"))
        robot.tick_hooks.append(lambda now: self._bump("ticks"))
        daemon.events.subscribe(self._on_event)
        robot.status_extras["fuzz_probe"] = self.snapshot

    @staticmethod
    def _wrap(obj: Any, name: str, after) -> None:
        orig = getattr(obj, name)

        def wrapper(*a, **k):
            r = orig(*a, **k)
            after(r, a, k)
            return r
        setattr(obj, name, wrapper)

    def _bump(self, key: str, really: bool = True) -> None:
        if really:
            with self.cond:
                self.c[key] += 1
                self.cond.notify_all()

    def _on_event(self, ev: dict) -> None:
        if ev.get("kind") == "navigation" and ev.get("state") == "started":
            self._bump("nav_starts")
        elif ev.get("kind") == "state":
            self._bump("state_events")

    def snapshot(self) -> dict:
        with self.cond:
            return dict(self.c)

    def wait_ticks(self, n: int, timeout: float = 10.0) -> bool:
        with self.cond:
            return self.cond.wait_for(lambda: self.c["ticks"] >= n, timeout)


class BadLogs(logging.Handler):
    """Keeps the log records that mean the daemon hit an unhandled exception."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        bad = (record.levelno >= logging.ERROR and (
            record.exc_info is not None or record.name.startswith("fetchd.daemon")
            or record.name == "asyncio")) or record.name == "fetchd.events"
        if bad:
            self.records.append(record)

    def take(self) -> list[str]:
        out, self.records = self.records, []
        return [f"log {r.name} {r.levelname}: {r.getMessage()}"
                + (f" [{r.exc_info[0].__name__}: {r.exc_info[1]}]" if r.exc_info else "")
                for r in out]


class NotifyDrain:
    """The systemd side of ``NOTIFY_SOCKET``: every datagram, drained by a thread."""

    def __init__(self, path: str) -> None:
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.sock.settimeout(0.2)    # only so close() is noticed; arrivals wake recv at once
        self.cond = threading.Condition()
        self.datagrams: list[bytes] = []
        self._stop = False
        self.thread = threading.Thread(target=self._run, name="fuzz-notify", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self._stop:
            try:
                data = self.sock.recv(65536)
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                return
            with self.cond:
                self.datagrams.append(data)
                self.cond.notify_all()

    def wait_count(self, n: int, timeout: float) -> bool:
        with self.cond:
            return self.cond.wait_for(lambda: len(self.datagrams) >= n, timeout)

    def wait_for_text(self, text: str, start: int, timeout: float) -> bool:
        """Wait until a datagram received after the first ``start`` contains ``text``."""
        with self.cond:
            return self.cond.wait_for(lambda: any(
                text in d.decode("utf-8", "replace") for d in self.datagrams[start:]), timeout)

    def close(self) -> None:
        self._stop = True
        self.thread.join(2.0)
        self.sock.close()


class Rig:
    """The daemon, its probes and one raw client connection."""

    def __init__(self) -> None:
        self.tmp = tempfile.mkdtemp(prefix="fzs", dir="/tmp")
        self.logs = BadLogs()
        for name in ("fetchd", "asyncio"):
            logging.getLogger(name).addHandler(self.logs)
        self.notify = NotifyDrain(f"{self.tmp}/notify")
        cfg = fconfig.load(None, {"daemon": {"socket": f"{self.tmp}/s.sock", "state_dir": self.tmp},
                                  "drivers": {"default": "fake"}, "control": RIG_CONTROL})
        self.daemon = Daemon(cfg, notifier=Notifier(f"{self.tmp}/notify"))
        try:
            self.daemon.start()
            self.probe = Probe(self.daemon)
            self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self.sock.connect(self.daemon.server.address)
        except BaseException:
            self.close()
            raise
        self.sock.setblocking(False)
        self._buf = bytearray()

    def params_of(self, name: str):
        return self.daemon.methods.get(name).params

    def object_keys(self) -> tuple[str, ...]:
        return tuple(self.daemon.drivers.devices["arm"].limits)

    def exchange(self, payload: bytes, want_ids: set[str], timeout: float = REPLY_TIMEOUT) -> list:
        """Send ``payload`` while reading replies (a pipeline never deadlocks on full
        buffers) until every id in ``want_ids`` has been answered. Returns the reply
        values in order; event notifications are checked and dropped."""
        sel = selectors.DefaultSelector()
        sel.register(self.sock, selectors.EVENT_READ | selectors.EVENT_WRITE)
        view, sent, out, waiting = memoryview(payload), 0, [], set(want_ids)
        deadline = time.monotonic() + timeout
        try:
            while waiting:
                ready = sel.select(max(0.0, deadline - time.monotonic()))
                if not ready:
                    raise TimeoutError(f"no reply for {sorted(waiting)[:3]} within {timeout} s")
                _, mask = ready[0]
                if mask & selectors.EVENT_WRITE and sent < len(view):
                    sent += self.sock.send(view[sent:sent + 262144])
                    if sent == len(view):
                        sel.modify(self.sock, selectors.EVENT_READ)
                if mask & selectors.EVENT_READ:
                    data = self.sock.recv(1 << 20)
                    if not data:
                        raise ConnectionError("the daemon closed the connection")
                    self._buf += data
                    *lines, rest = self._buf.split(b"\n")
                    self._buf = bytearray(rest)
                    for line in lines:
                        value = _parse_reply(line)
                        if isinstance(value, dict) and "method" in value and "id" not in value:
                            out.append(_EVENT) if _event_ok(value) else out.append(_Bad(line))
                            continue
                        out.append(value)
                        if isinstance(value, dict) and isinstance(value.get("id"), str):
                            waiting.discard(value["id"])
        finally:
            sel.close()
        return [v for v in out if v is not _EVENT]

    def close(self) -> None:
        sock = getattr(self, "sock", None)
        if sock is not None:
            sock.close()
        self.daemon.shutdown()
        self.notify.close()
        for name in ("fetchd", "asyncio"):
            logging.getLogger(name).removeHandler(self.logs)
        shutil.rmtree(self.tmp, ignore_errors=True)


class _Bad:
    """A line from the daemon that is not strict UTF-8 JSON (or a malformed event)."""

    def __init__(self, line: bytes) -> None:
        self.line = line

    def __repr__(self) -> str:
        return f"<bad line {bytes(self.line[:120])!r}>"


_EVENT = object()
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\ud800-\udfff]")


def _reject(name: str) -> Any:
    raise ValueError(name)


def _parse_reply(line: bytes) -> Any:
    try:
        return json.loads(line.decode("utf-8"), parse_constant=_reject)
    except ValueError:
        return _Bad(line)


def _event_ok(msg: dict) -> bool:
    params = msg.get("params")
    return (msg.get("method") == "event" and msg.get("jsonrpc") == "2.0" and isinstance(params, dict)
            and params.get("kind") in EVENT_KINDS)


def _short(value: Any, n: int = 300) -> str:
    text = value.decode("utf-8", "backslashreplace") if isinstance(value, (bytes, bytearray)) \
        else repr(value)
    return text if len(text) <= n else text[:n] + f"...(+{len(text) - n})"


class Runner:
    """Runs examples against a Rig and returns the invariant violations found."""

    def __init__(self, rig: Rig, surface: fs.Surface) -> None:
        self.rig = rig
        self.surface = surface
        self.renderer = fs.Renderer()
        self.cases = 0
        self.stats: collections.Counter = collections.Counter()
        self._sentinel = 0
        self.rest: dict | None = None      # the status (with probe) last confirmed at rest
        self._bus_failures = rig.daemon.events.failures
        self.settle()

    # -- one example -------------------------------------------------------------------
    def run(self, cases: list[list[Any]]) -> list[str]:
        """Invariants, per case: every line gets exactly the replies JSON-RPC requires (a
        request with an id one, a notification none), each a well-formed response with
        the right id and a standard code, never -32603; a structured request gets the
        code its spec says; ``status`` answers after every case; no motion is accepted
        unless the case contained a successful (or notified) motion call, and while no
        such call has been made since the robot was at rest, status shows zero velocity,
        no command, the same pose and no new driver command. Per example: no unhandled
        exception logged, no failing event subscriber, every systemd datagram is clean
        UTF-8, and state changes still reach systemd as STATUS=."""
        problems: list[str] = []
        lines, sentinels = [], []
        for case in cases:
            rendered = [self.renderer.line(m) for m in case]
            self._sentinel += 1
            sid = f"fuzz-sentinel-{self._sentinel}"
            sentinels.append(sid)
            lines.append(rendered)
        payload = b"".join(b"".join(ln + b"\n" for ln in rendered) + _status(sid) + b"\n"
                           for rendered, sid in zip(lines, sentinels))
        notify_before = len(self.rig.notify.datagrams)
        states_before = self.rig.probe.snapshot()["state_events"]
        try:
            replies = self.rig.exchange(payload, set(sentinels))
        except (TimeoutError, ConnectionError) as exc:
            problems.append(f"connection: {exc}")
            self._reconnect()
            return problems + self._finish(at_rest=False)
        prev, at_rest, i = self.rest, True, 0
        if prev is None:
            return problems + ["no rest baseline: the previous settle failed"] + self._finish(False)
        for k, (rendered, sid) in enumerate(zip(lines, sentinels)):
            j = next((n for n in range(i, len(replies)) if _is_sentinel(replies[n], sid)), None)
            if j is None:
                problems.append(f"case {k}: the status sentinels came back out of order")
                break
            case_replies, status_reply = replies[i:j], replies[j]
            i = j + 1
            self.cases += 1
            found, moved = self._check_case(rendered, case_replies, prev)
            cur = _status_of(status_reply)
            if cur is None:
                found.append(f"status after the case failed: {_short(status_reply)}")
            else:
                if moved is None:      # reset_estop with a fault latched may run the stall probe
                    moved = prev.get("fault") is not None or cur.get("fault") is not None
                at_rest = at_rest and not moved
                found += self._check_motion(prev, cur, moved, at_rest)
                prev = cur
            problems += [f"case {k}: {p}; lines {[_short(x, 200) for x in rendered]}" for p in found]
        problems += self._finish(at_rest, prev, notify_before, states_before)
        return problems

    def _check_case(self, rendered: list[bytes], replies: list, prev: dict) -> tuple[list[str], Any]:
        found: list[str] = []
        expects = [fs.expect_line(ln) for ln in rendered]
        if sum(e.replies for e in expects) != len(replies):
            return [f"expected {sum(e.replies for e in expects)} replies, got {len(replies)}: "
                    f"{_short(replies)}"], True
        moved: Any = False
        it = iter(replies)
        for e in expects:
            reply = next(it) if e.replies else None
            got = [] if reply is None else (reply if isinstance(reply, list) and e.batch else [reply])
            if e.replies and (e.batch != isinstance(reply, list) or not got):
                found.append(f"reply shape: {_short(reply)}")
                continue
            for r in got:
                why = fs.response_problem(r)
                if why:
                    found.append(f"{why}: {_short(r)}")
                    continue
                self.stats[r["error"]["code"] if "error" in r else "result"] += 1
                want = self.renderer.expect.pop(fs.canon(r["id"]), None)
                code = r["error"]["code"] if "error" in r else None
                if want == "ok" and code in fs.PROTOCOL_CODES:
                    found.append(f"valid request refused with {code}: {_short(r)}")
                elif want not in (None, "ok") and code != want:
                    found.append(f"expected error {want}, got {_short(r)}")
            if found:
                continue
            want_ids = collections.Counter(fs.canon(x.echo) for x in e.answered)
            if collections.Counter(fs.canon(r["id"]) for r in got) != want_ids:
                found.append(f"reply ids {[r['id'] for r in got]!r} != {[x.echo for x in e.answered]!r}")
            if not e.batch and got and e.entries[0].code is not None and (
                    got[0].get("error", {}).get("code") != e.entries[0].code):
                found.append(f"expected error {e.entries[0].code}: {_short(got[0])}")
            ok_ids = {fs.canon(r["id"]) for r in got if "result" in r}
            for x in e.entries:
                if x.method in fs.MOTION_METHODS and (x.notification or fs.canon(x.echo) in ok_ids):
                    moved = True
                elif x.method == "reset_estop" and (x.notification or fs.canon(x.echo) in ok_ids):
                    moved = moved or None
        return found, moved

    def _check_motion(self, prev: dict, cur: dict, moved: bool, at_rest: bool) -> list[str]:
        p, c = prev["fuzz_probe"], cur["fuzz_probe"]
        accepted = sum(c[k] - p[k] for k in ("rpc_drive", "rpc_joints", "nav_starts"))
        found = []
        if accepted and not moved:
            found.append(f"{accepted} motion command(s) accepted without a valid motion call")
        if moved:
            self.stats["motion cases"] += 1
        if at_rest and self.rest is not None:
            self.stats["rest checks"] += 1
            r = self.rest
            if cur["velocity"] != {"linear": 0.0, "angular": 0.0} or cur["command"] is not None:
                found.append(f"moving at rest: velocity {cur['velocity']}, command {cur['command']}")
            if cur["pose"] != r["pose"]:
                found.append(f"pose changed at rest: {r['pose']} -> {cur['pose']}")
            for k in ("base_moves", "joint_moves"):
                if c[k] != r["fuzz_probe"][k]:
                    found.append(f"{c[k] - r['fuzz_probe'][k]} driver {k} at rest")
        return found

    # -- between examples --------------------------------------------------------------
    def _finish(self, at_rest: bool, last: dict | None = None, notify_before: int = 0,
                states_before: int = 0) -> list[str]:
        found = []
        if at_rest and last is not None and self.rest is not None:
            # a motion accepted by mistake reaches the drivers on a later tick: wait two
            self.rig.probe.wait_ticks(last["fuzz_probe"]["ticks"] + 2)
            now = self._calls(["status"])[0]
            if isinstance(now, dict):
                found += [f"after the example: {p}" for p in self._check_motion(last, now, False, True)]
                last = now
        found += self.settle(last, still=at_rest)
        found += self.rig.logs.take()
        failures = self.rig.daemon.events.failures
        if failures != self._bus_failures:
            found.append(f"{failures - self._bus_failures} event subscriber failure(s)")
            self._bus_failures = failures
        states = self.rig.probe.snapshot()["state_events"]
        if states > states_before and not self.rig.notify.wait_count(notify_before + 1, 5.0):
            found.append(f"{states - states_before} state change(s) but no systemd datagram")
        with self.rig.notify.cond:
            fresh = self.rig.notify.datagrams[notify_before:]
        for d in fresh:
            try:
                text = d.decode("utf-8")
            except UnicodeDecodeError:
                found.append(f"systemd datagram is not UTF-8: {d[:120]!r}")
                continue
            if any(not ln.partition("=")[1] or _CONTROL.search(ln) for ln in text.split("\n")):
                found.append(f"systemd datagram is not clean KEY=VALUE lines: {text[:120]!r}")
        return found

    def settle(self, last: dict | None = None, still: bool = False) -> list[str]:
        """Stop, release the e-stop, unsubscribe; confirm the rest and record it as the
        baseline. Confirming means waiting two loop ticks after the stop, unless
        ``still`` (the caller saw nothing move since the last rest) and no fault is
        latched (a reset with a stall fault runs the stall probe, which moves)."""
        status = last
        for attempt in range(5):
            if not isinstance(status, dict):
                status = self._calls(["status"])[0]
            fault = not isinstance(status, dict) or status["fault"] is not None
            reset = fault or status["estop"]["latched"]
            status = self._calls(["stop", "unsubscribe"] + ["reset_estop"] * reset + ["status"])[-1]
            if not isinstance(status, dict):
                continue
            if not still or fault or attempt:
                self.rig.probe.wait_ticks(status["fuzz_probe"]["ticks"] + 2)
                status = self._calls(["status"])[0]
            if (isinstance(status, dict) and status["velocity"] == {"linear": 0.0, "angular": 0.0}
                    and status["command"] is None and status["navigation"]["job"] is None):
                self.rest = status
                return []
        self.rest = None
        return [f"could not bring the robot to rest: {_short(status)}"]

    def _calls(self, methods: list[str]) -> list[Any]:
        """Pipelined calls of param-less methods; each result, or None for an error."""
        sids = []
        for _ in methods:
            self._sentinel += 1
            sids.append(f"fuzz-call-{self._sentinel}")
        payload = b"".join(_request(sid, m) + b"\n" for sid, m in zip(sids, methods))
        try:
            replies = self.rig.exchange(payload, set(sids))
        except (TimeoutError, ConnectionError):
            self._reconnect()
            return [None] * len(methods)
        by_id = {r["id"]: r for r in replies if isinstance(r, dict) and r.get("id") in sids}
        return [by_id.get(sid, {}).get("result") for sid in sids]

    def _reconnect(self) -> None:
        self.rig.sock.close()
        self.rig.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.rig.sock.connect(self.rig.daemon.server.address)
        self.rig.sock.setblocking(False)
        self.rig._buf = bytearray()


def _request(sid: str, method: str) -> bytes:
    return json.dumps({"jsonrpc": "2.0", "id": sid, "method": method}).encode()


def _status(sid: str) -> bytes:
    return _request(sid, "status")


def _is_sentinel(reply: Any, sid: str) -> bool:
    return isinstance(reply, dict) and reply.get("id") == sid


def _status_of(reply: Any) -> dict | None:
    result = reply.get("result") if isinstance(reply, dict) else None
    ok = isinstance(result, dict) and "fuzz_probe" in result and "state" in result
    return result if ok else None


def make_runner() -> tuple[Rig, Runner]:
    """Start a rig and a runner on it, the surface read with ``methods`` over the socket."""
    rig = Rig()
    try:
        listing = rig.exchange(_request("fuzz-methods", "methods") + b"\n", {"fuzz-methods"})
        methods = next(r for r in listing if _is_sentinel(r, "fuzz-methods"))["result"]
        surface = fs.surface_from(methods, rig.params_of, rig.object_keys())
        return rig, Runner(rig, surface)
    except BaseException:
        rig.close()
        raise
