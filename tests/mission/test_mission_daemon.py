"""The mission's socket methods on a real daemon with the fake drivers: refusals, the queue, jobs, cancel, kill -9.

The fake world has nothing to find, so a fetch stays in SEARCH (the navigator
turns and explores) until it is cancelled: exactly what the queue, ``mission``
and ``cancel`` need. Refusals must name what was wrong and what is allowed,
and start nothing. The last test runs ``fetchd run`` as a child process,
SIGKILLs it mid-mission and restarts it on the same state directory: the job
is reported ``interrupted`` and nothing moves.
"""

from __future__ import annotations

import io
import json
import shutil
import signal
import subprocess
import tempfile
import threading
import time

import pytest

from fetchd import config as fconfig
from fetchd.cli.fetchctl import EXIT_OK, EXIT_REMOTE_ERROR, main
from fetchd.daemon.app import Daemon
from fetchd.daemon.client import RemoteError, connect
from fetchd.daemon.systemd import Notifier

QUEUE_SIZE = 2
BINS = [{"id": 0, "name": "banana bin"}]


def ctl(sock: str, *argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(["--socket", sock, *argv], out=out, err=err)
    return code, out.getvalue(), err.getvalue()


class MissionEvents:
    """Collects ``mission`` events; :meth:`wait` blocks on a condition until one matches."""

    def __init__(self, bus) -> None:
        self.events: list[dict] = []
        self._cond = threading.Condition()
        self._unsubscribe = bus.subscribe(self._on)

    def _on(self, ev: dict) -> None:
        if ev.get("kind") == "mission":
            with self._cond:
                self.events.append(ev)
                self._cond.notify_all()

    def wait(self, match, timeout: float = 30.0) -> dict:
        with self._cond:
            ok = self._cond.wait_for(lambda: any(match(e) for e in self.events), timeout)
            assert ok, f"no matching mission event in {timeout} s; got {self.events[-5:]}"
            return next(e for e in self.events if match(e))

    def close(self) -> None:
        self._unsubscribe()


@pytest.fixture(scope="module")
def daemon():
    tmp = tempfile.mkdtemp(prefix="fdmi", dir="/tmp")
    cfg = fconfig.load(None, {"daemon": {"socket": f"{tmp}/s.sock", "state_dir": tmp},
                              "drivers": {"default": "fake"}, "mission": {"queue_size": QUEUE_SIZE},
                              "tags": {"destinations": BINS}})
    d = Daemon(cfg, notifier=Notifier(None))
    d.start()
    try:
        yield d
    finally:
        d.shutdown()
        shutil.rmtree(tmp, ignore_errors=True)


@pytest.fixture
def events(daemon):
    ev = MissionEvents(daemon.events)
    yield ev
    ev.close()
    if daemon.mission.active() or daemon.mission.status()["queued"]:   # leave nothing running
        daemon.mission.cancel("test teardown")


def _terminal(job: int):
    return lambda e: e.get("job") == job and e.get("outcome") is not None


@pytest.mark.parametrize("params, code, words", [
    ({"object": "unicorn", "to": None}, "NO_OBJECT", ["'unicorn' is no object I know", "banana", "cup"]),
    ({"object": "person", "to": None}, "NOT_GRASPABLE", ["I cannot pick up a person", "I can fetch"]),
    ({"object": "chair", "to": None}, "NOT_GRASPABLE", ["I cannot pick up a chair"]),
    ({"object": "banana", "to": "bob"}, "UNKNOWN_PERSON", ["anyone called 'bob'", "faces add"]),
    ({"object": "banana", "to": "person:astronaut"}, "UNKNOWN_PERSON", ["'astronaut'"]),
    ({"object": "banana", "to": "kitchen bin"}, "UNKNOWN_PERSON", ["anyone called 'kitchen bin'",
                                                                   "nor is there a bin called that", "banana bin"]),
    ({"object": "banana", "to": "tag:99999"}, "BAD_TAG", ["there is no tag 99999", "from 0 to"]),
    ({"object": "banana", "to": "tag:two"}, "BAD_TAG", ["a tag id is a whole number"]),
])
def test_fetch_refuses_what_the_robot_does_not_know_and_starts_nothing(daemon, events, params, code, words):
    before = daemon.mission.jobs(1000)
    with connect(daemon.server.address) as c:
        with pytest.raises(RemoteError) as exc:
            c.call("fetch", params)
        assert f"fetch refused ({code})" in str(exc.value)
        for w in words:
            assert w in str(exc.value)
        assert c.call("mission")["mission"] is None or not daemon.mission.active()
    assert daemon.mission.jobs(1000) == before
    assert not events.events


@pytest.mark.parametrize("text, words", [
    ("bring me the unicorn", ["unicorn"]),
    ("put the banana in the kitchen bin", ["kitchen"]),
    ("", ["empty"]),
])
def test_command_refuses_with_the_parser_error(daemon, events, text, words):
    before = daemon.mission.jobs(1000)
    code, out, err = ctl(daemon.server.address, "say", text)
    assert code == EXIT_REMOTE_ERROR and "refused" in err, (out, err)
    for w in words:
        assert w in err.lower()
    assert daemon.mission.jobs(1000) == before and not events.events


def test_queue_jobs_mission_and_cancel_of_the_queued_and_running_jobs(daemon, events):
    sock = daemon.server.address
    code, out, _ = ctl(sock, "--json", "fetch", "banana")
    assert code == EXIT_OK
    first = json.loads(out)
    assert first["queued"] is False and first["command"]["destination"] == {"kind": "home"}
    events.wait(lambda e: e.get("job") == first["job"] and e.get("phase") == "SEARCH")
    code, out, _ = ctl(sock, "--json", "fetch", "cup", "--to", "banana bin")
    second = json.loads(out)
    assert code == EXIT_OK and second["queued"] is True
    assert second["command"]["destination"] == {"kind": "tag", "id": 0, "name": "banana bin"}
    code, out, _ = ctl(sock, "say", "put the bottle in tag zero")
    assert code == EXIT_OK and "(queued)" in out
    third = first["job"] + 2
    # a full queue refuses, and says what to do
    code, out, err = ctl(sock, "fetch", "bowl")
    assert code == EXIT_REMOTE_ERROR and "queue is full" in err and "mission.queue_size" in err
    # `mission`: the running job's phase and the queue behind it
    code, out, _ = ctl(sock, "mission")
    assert code == EXIT_OK and f"job {first['job']} SEARCH" in out and f"queued [{second['job']}, {third}]" in out
    status = daemon.mission.status()
    assert status["mission"]["job"] == first["job"] and status["queued"] == [second["job"], third]
    # `jobs`: the journal, newest first, the refused fetch not in it
    code, out, _ = ctl(sock, "--json", "jobs")
    jobs = json.loads(out)["jobs"]
    assert [j["id"] for j in jobs[:3]] == [third, second["job"], first["job"]]
    assert [j["state"] for j in jobs[:3]] == ["LISTEN", "LISTEN", "SEARCH"]
    assert jobs[1]["command"]["source"] == "fetch" and jobs[0]["command"]["transcript"] == "put the bottle in tag zero"
    assert all(j["outcome"] is None for j in jobs[:3])
    # cancel: the queued jobs are dropped and journalled, the running one ends CANCELLED
    with connect(sock) as c:
        res = c.call("cancel", {"reason": "the test is done"})
    assert res["cancelled_queued"] == [second["job"], third]
    end = events.wait(_terminal(first["job"]))
    assert end["phase"] == "CANCELLED" and end["outcome"]["cause"] == "cancelled"
    assert "the test is done" in end["outcome"]["reason"]
    jobs = {j["id"]: j for j in daemon.mission.jobs(10)}
    assert jobs[second["job"]]["state"] == "CANCELLED" and jobs[second["job"]]["reason"] == "cancelled while queued"
    assert jobs[third]["outcome"] == "cancelled" and jobs[first["job"]]["outcome"] == "cancelled"
    # wall-clock dates in the journal (not the mission clock)
    assert all(abs(j["created"] - time.time()) < 3600 and abs(j["finished"] - time.time()) < 3600
               for j in jobs.values() if j["id"] >= first["job"])
    # nothing is started after a cancel, and the base is stopped
    assert daemon.mission.status()["queued"] == [] and not daemon.mission.active()
    assert daemon.navigator.status()["job"] is None
    code, out, _ = ctl(sock, "jobs")
    assert code == EXIT_OK and f"{first['job']:>4}  CANCELLED" in out and "cancelled while queued" in out


def test_a_mission_that_cannot_start_moving_fails_refused_and_the_next_job_runs(daemon, events):
    """With the e-stop latched the first effect is refused: the job ends FAILED (refused) at
    once, saying why, and the one behind it is started (and refused the same way)."""
    with connect(daemon.server.address) as c:
        c.call("estop", {"reason": "test: latched"})
        try:
            a = c.call("fetch", {"object": "banana", "to": None})["job"]
            b = c.call("command", {"text": "get the cup"})["job"]
            end_a = events.wait(_terminal(a))
            end_b = events.wait(_terminal(b))
        finally:
            c.call("reset_estop")
    for end in (end_a, end_b):
        assert end["phase"] == "FAILED" and end["outcome"]["cause"] == "refused", end
        assert end["outcome"]["phase"] == "SEARCH" and "could not start" in end["outcome"]["reason"]
    order = events.events
    assert order.index(end_a) < min(k for k, e in enumerate(order) if e.get("job") == b and e.get("phase"))
    assert daemon.navigator.status()["job"] is None


def test_listen_to_an_espeak_recording_starts_the_spoken_job(daemon, events, tmp_path):
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed")
    pytest.importorskip("pocketsphinx")
    wav = tmp_path / "bring.wav"
    subprocess.run(["espeak-ng", "-v", "en-us", "-s", "150", "-w", str(wav), "bring me the banana"], check=True)
    sock = daemon.server.address
    # the socket method itself, with room for a first decoder build on a loaded machine
    # (fetchctl's client waits 10 s; building the grammar and decoder took 8 s here under load)
    with connect(sock, timeout=120.0) as c:
        res = c.call("listen", {"wav": str(wav)})
    assert res["command"] == {"action": "fetch", "object": "banana", "destination": {"kind": "home"}}
    assert "banana" in res["transcript"]["text"]
    events.wait(lambda e: e.get("job") == res["job"] and e.get("phase") == "SEARCH")
    job = daemon.mission.jobs(1)[0]
    assert job["id"] == res["job"] and job["command"]["source"] == "voice"
    assert job["command"]["transcript"] == res["transcript"]["text"]
    with connect(sock) as c:
        c.call("cancel", {"reason": "heard enough"})
    events.wait(_terminal(res["job"]))          # (cancel itself is the queue test's)


def test_listen_to_a_missing_wav_is_refused(daemon, events):
    code, out, err = ctl(daemon.server.address, "listen", "--wav", "/tmp/fetchd-no-such-recording.wav")
    assert code == EXIT_REMOTE_ERROR and "no such WAV file" in err, (out, err)
    # nothing started (a report may still arrive for the job an earlier test ended)
    assert not [e for e in events.events if e.get("state") != "report"]


def kill_during(args: list[str], phase: str, start: tuple[str, dict], config_path: str | None = None,
                timeout: float = 600.0) -> int:
    """Run ``fetchd run ARGS`` as a child, start a mission with ``start`` (method, params), wait
    for its ``phase`` event and SIGKILL the daemon there; the job's id."""
    from fetchd.daemon.launcher import DaemonProcess

    with DaemonProcess(args, config_path=config_path) as d:
        with connect(d.socket_path, timeout=60.0) as watch, connect(d.socket_path, timeout=60.0) as c:
            watch.subscribe(["mission"])
            job = c.call(*start)["job"]
            deadline = time.monotonic() + timeout
            while True:
                assert time.monotonic() < deadline, f"job {job} never reached {phase}"
                try:
                    ev = watch.next_event(timeout=30.0)
                except TimeoutError:
                    continue
                assert not (ev.get("job") == job and ev.get("outcome")), f"job {job} ended before {phase}: {ev}"
                if ev.get("job") == job and ev.get("phase") == phase:
                    break
            d.proc.send_signal(signal.SIGKILL)
            d.proc.wait(30)
        assert d.proc.returncode == -signal.SIGKILL
    return job


def assert_interrupted_and_still(state_dir: str, job: int, phase: str, overrides: dict) -> None:
    """Restart on ``state_dir``: ``fetchctl jobs`` shows ``job`` interrupted in ``phase``, no mission
    runs, and over a second of the daemon's clock neither the base nor the arm moves."""
    over = {k: dict(v) for k, v in overrides.items()}
    over.setdefault("daemon", {}).update({"socket": f"{state_dir}/again.sock", "state_dir": state_dir})
    d = Daemon(fconfig.load(None, over), notifier=Notifier(None))
    d.start()
    try:
        sock = d.server.address
        code, out, _ = ctl(sock, "jobs")
        assert code == EXIT_OK
        line = next(ln for ln in out.splitlines() if ln.split()[0] == str(job))
        assert phase in line and "interrupted" in line and f"during {phase}" in line and "not resumed" in line, out
        code, out, _ = ctl(sock, "mission")
        assert code == EXIT_OK and out.startswith("no mission") and f"interrupted jobs: [{job}]" in out, out
        arm, clock = d.drivers["arm"], d.robot.clock
        first, t0 = arm.joint_state(), clock.now()
        pose0 = d.robot.status()["pose"]
        deadline = time.monotonic() + 60.0
        while clock.now() - t0 < 1.0:       # polls a condition: the clock is the daemon's to advance
            assert time.monotonic() < deadline, "the daemon's clock did not advance"
            st = d.robot.status()
            assert st["velocity"] == {"linear": 0.0, "angular": 0.0} and st["command"] is None, st
            assert d.navigator.status()["job"] is None and d.manipulator.status()["job"] is None
            assert not d.mission.active() and d.mission.status()["interrupted"] == [job]
            time.sleep(0.02)
        last = arm.joint_state()
        moved = {n: abs(a - b) for n, a, b in zip(first.names, first.position, last.position) if abs(a - b) > 1e-3}
        assert not moved, f"arm joints moved after the restart: {moved}"
        assert all(abs(v) < 1e-2 for v in last.velocity), last
        pose = d.robot.status()["pose"]
        assert all(abs(pose[k] - pose0[k]) < 1e-4 for k in ("x", "y", "theta")), (pose0, pose)
    finally:
        d.shutdown()


def test_kill_9_mid_mission_then_restart_reports_interrupted_and_nothing_moves():
    state = tempfile.mkdtemp(prefix="fdk9", dir="/tmp")
    try:
        job = kill_during(["--driver", "fake", "--state-dir", state], "SEARCH",
                          ("fetch", {"object": "banana", "to": None}))
        assert_interrupted_and_still(state, job, "SEARCH", {"drivers": {"default": "fake"}})
    finally:
        shutil.rmtree(state, ignore_errors=True)


def test_the_navigator_names_its_target_cheaply_for_the_per_frame_face_gate(daemon):
    """The face-recognition gate asks ``navigator.target()`` every frame (never a status dict):
    it is the running approach's target, and None once the job has ended."""
    with connect(daemon.server.address) as c:     # a latch an earlier test left must not refuse the approach
        c.call("reset_estop")
    assert daemon.navigator.target() is None
    daemon.navigator.approach("cup")
    try:
        target = daemon.navigator.target()
        assert target is not None and str(target) == "cup"
        assert target.kind.value == "object"
    finally:
        daemon.navigator.cancel("test done")
    assert daemon.navigator.target() is None
