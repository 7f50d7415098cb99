"""One whole fetch mission in the simulator, judged on ground truth: for tests and ``bench/mission.py``.

Runs a whole daemon in-process on the lockstep clock (drivers, loop,
perception, navigator, manipulator, mission runner), starts one mission
through its socket — ``command`` (words), ``fetch`` (object and destination)
or ``listen`` (a WAV file), or any caller-given start such as ``fetchctl`` —
and waits for the mission's terminal event. Then it reads what the robot
never sees: the simulator's ground truth, judged by
:func:`~fetchd.sim_driver.delivery.judge_delivery`, and what the robot wrote down:
the job's journal (per-phase durations on the sim clock, recoveries used) and
its report folder.

The mission's own verdict and the truth's are kept apart: ``success`` needs
both — DONE, and the object really at its destination and released — so a
benchmark can count the missions that said DONE wrongly. A mission out of its
budget (``sim_timeout`` of sim time, a load-independent limit, or
``wall_timeout``) is cancelled and reported as ``timeout``.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from ..sim_driver.delivery import Delivery, judge_delivery, settled_truth
from .episode import sim_daemon

#: how long (wall s) a cancelled mission may take to reach its terminal phase
CANCEL_GRACE = 30.0
#: the navigation and manipulation notes an episode keeps, the latest ones
TRAIL_LENGTH = 80


@dataclass(frozen=True)
class MissionEpisode:
    """What one mission did and what the truth says of it."""

    command: dict                     #: the validated command (object, destination)
    job: int
    result: str                       #: done | failed | cancelled | timeout (the mission's, or the budget's)
    cause: str                        #: the mission cause (delivered, not_found, ...; timeout)
    reason: str
    phase: str                        #: the phase it ended in (for a failure, where it failed)
    delivery: Delivery                #: the verdict on truth
    phases: list[str]                 #: phases entered, in order (repeats included)
    durations: dict[str, float]       #: sim seconds per phase, summed over its visits (journal)
    recoveries: dict[str, int]        #: recovery kind -> times used (journal)
    sim_time: float                   #: sim seconds from the command to the end
    wall_time: float
    report: str | None = None         #: the job's report folder
    transcript: str | None = None     #: what ``listen`` heard
    events: list[dict] = field(default_factory=list, repr=False)
    #: the latest navigation and manipulation notes, mission phases and recoveries, each
    #: ``[sim s, kind, note, [x, y]]`` with the robot's true position in the world frame: what a
    #: failed episode was doing when it ended (a search out of time says only "timeout")
    trail: list[list] = field(default_factory=list, repr=False)

    @property
    def success(self) -> bool:
        """DONE by the mission and delivered by the truth."""
        return self.result == "done" and self.delivery.delivered

    def reached(self, phase: str) -> bool:
        """Whether the mission got as far as ``phase`` (entered it at least once)."""
        return phase in self.phases

    def passed(self, phase: str) -> bool:
        """Whether the mission went on from ``phase`` to a later one (:func:`went_past`)."""
        return went_past(self.phases, phase)


def sim_overrides(world: str = "home-1", seed: int = 1, width: int = 320, height: int = 240,
                  nav: str = "mapped", extra: Mapping[str, Mapping[str, Any]] | None = None) -> dict:
    """Config overrides for a mission episode: the world, a ``width``×``height`` camera with what
    is tuned in pixels kept at its 640-px reach — the navigator's re-centring thresholds (the
    same angles) and the face finder's upsampling (HOG finds faces of about 40 px: at 320 px
    one more upsampling finds them as far away as at 640) — the navigation mode, and
    ``extra`` merged on top, section by section."""
    upsample = min(3, max(0, 1 + round(math.log2(640 / width))))
    over: dict[str, dict] = {
        "sim": {"world": world, "seed": seed, "camera_width": width, "camera_height": height},
        "navigation": {"mode": nav, "drift_stop_px": round(60 * width / 640),
                       "drift_resume_px": round(40 * width / 640)},
        "faces": {"upsample": upsample},
    }
    for section, table in (extra or {}).items():
        over.setdefault(section, {}).update(table)
    return over


def rpc_start(method: str, params: Mapping[str, Any]) -> Callable[[str], dict]:
    """A start that calls socket method ``method`` (command, fetch, listen) with ``params``."""
    def start(socket_path: str) -> dict:
        from ..daemon.client import connect
        with connect(socket_path, timeout=60.0) as client:
            return client.call(method, dict(params))
    return start


def run_mission(start: Callable[[str], Mapping[str, Any]], overrides: Mapping[str, Any] | None = None,
                wall_timeout: float = 1800.0, sim_timeout: float | None = 1500.0,
                on_event: Callable[[dict], None] | None = None,
                on_any_event: Callable[[str, dict], None] | None = None) -> MissionEpisode:
    """Start a sim daemon with ``overrides``, start a mission with ``start(socket_path)`` (it
    returns what the socket method did: ``job``, ``command``, maybe ``transcript``), wait for its
    end within the budgets, and judge it. ``on_event`` sees every ``mission`` event as it comes;
    ``on_any_event(socket_path, event)`` every event of any kind (a test that acts on the daemon
    at a given moment, e.g. ``fetchctl release`` once the hand-over pose is reached: it must not
    block, it runs on the publishing thread)."""
    daemon = sim_daemon(overrides, "fetchd-mi-")
    seen: list[dict] = []
    ended = threading.Event()
    reported = threading.Event()
    lock = threading.Lock()
    job_box: dict[str, Any] = {}

    def on(ev: dict) -> None:
        if ev.get("kind") != "mission":
            return
        with lock:
            seen.append(ev)
            job = job_box.get("job")
        if on_event is not None:
            on_event(ev)
        if job is not None and ev.get("job") == job:
            if ev.get("outcome"):
                ended.set()
            if ev.get("state") == "report":
                reported.set()
    daemon.events.subscribe(on)
    trail: collections.deque = collections.deque(maxlen=TRAIL_LENGTH)
    truth_box: dict[str, Any] = {}

    def note(ev: dict) -> None:
        text = ev.get("note") or ev.get("reason")
        if ev.get("kind") == "mission":
            text = ev.get("recovery") or ev.get("phase")
        if ev.get("kind") in ("navigation", "manipulation", "mission") and text and "truth" in truth_box:
            robot = truth_box["truth"].robot_pose()
            trail.append([round(daemon.robot.clock.now(), 1), ev["kind"], str(text)[:200],
                          [round(robot[0], 2), round(robot[1], 2)]])
    daemon.events.subscribe(note)
    t0 = time.monotonic()
    try:
        daemon.start()
        if on_any_event is not None:          # from now on: the socket exists
            address = daemon.server.address
            daemon.events.subscribe(lambda ev: on_any_event(address, ev))
        truth = daemon.drivers.providers["sim"].truth
        truth_box["truth"] = truth
        before = _truth(daemon)
        started = dict(start(daemon.server.address))
        job = int(started["job"])
        with lock:
            job_box["job"] = job
            if any(e.get("job") == job and e.get("outcome") for e in seen):
                ended.set()              # it ended before we knew its id (a refusal is an exception)
        timed_out = _wait(daemon, truth, before["time"], ended, t0, wall_timeout, sim_timeout)
        reported.wait(10.0)
        after = settled_truth(lambda: _truth(daemon))
        record = daemon.mission.journal.job(job) or {}
        state_dir = daemon.config["daemon"]["state_dir"]
    finally:
        daemon.shutdown()
    events = [e for e in seen if e.get("job") == job]
    final = next((e for e in reversed(events) if e.get("outcome")), None)
    outcome = final["outcome"] if final else {"result": "timeout", "cause": "timeout",
                                              "reason": "the mission did not end", "phase": "?"}
    result = "timeout" if timed_out else outcome["result"]
    reason = f"{timed_out} (then {outcome['result']}: {outcome['reason']})" if timed_out else outcome["reason"]
    phases = [t["phase"] for t in record.get("transitions", [])] or [e["phase"] for e in events if e.get("phase")]
    recoveries = collections.Counter(a["kind"] for a in record.get("attempts", []))
    steps = record.get("transitions", [])
    # from the command to the terminal transition (or, without one, to the truth's last look)
    sim_time = ((steps[-1]["at"] if final else after["time"]) - steps[0]["at"]) if steps else math.nan
    report = next((e["report"] for e in events if e.get("state") == "report"), None)
    transcript = (started.get("transcript") or {}).get("text")
    return MissionEpisode(dict(started["command"]), job, result, "timeout" if timed_out else outcome["cause"],
                          reason, str(outcome.get("phase", "")), judge_delivery(started["command"], before, after),
                          phases, dict(record.get("durations", {})), dict(recoveries), float(sim_time),
                          time.monotonic() - t0, report or (f"{state_dir}/jobs/{job}" if final else None),
                          transcript, events, list(trail))


def _truth(daemon) -> dict:
    """The world's truth, with each bin's yaw and size from the world's description (the
    ``sim_truth`` method gives centres only)."""
    provider = daemon.drivers.providers["sim"]
    truth = provider.truth.to_dict()
    specs = {b.tag_id: b for b in provider.truth.sim.spec.bins}
    for b in truth["bins"]:
        spec = specs.get(b["tag_id"])
        if spec is not None:
            b.update(yaw=spec.yaw, size=tuple(spec.size))
    return truth


def _wait(daemon, truth, sim_t0: float, ended: threading.Event, t0: float, wall_timeout: float,
          sim_timeout: float | None) -> str | None:
    """Wait for the mission's end; past a budget, cancel it and say which budget ran out."""
    while not ended.wait(0.5):
        if time.monotonic() - t0 > wall_timeout:
            why = f"no end in {wall_timeout:g} s of wall time"
        elif sim_timeout is not None and truth.to_dict()["time"] - sim_t0 > sim_timeout:
            why = f"no end in {sim_timeout:g} s of sim time"
        else:
            continue
        daemon.mission.cancel(why)
        ended.wait(CANCEL_GRACE)
        return why
    return None


def went_past(phases: list[str], phase: str) -> bool:
    """Whether a mission whose phases were ``phases`` (in order) entered ``phase`` and later went
    on to a phase after it in the fetch (or DONE): that phase's own success, for per-phase rates."""
    from ..mission.phases import Phase
    order = [p.value for p in Phase if not p.terminal] + [Phase.DONE.value]
    if phase not in order or phase not in phases:
        return False
    later = set(order[order.index(phase) + 1:])
    return any(p in later for p in phases[phases.index(phase) + 1:])
