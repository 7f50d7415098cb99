"""One pick or grasp in the simulator, judged on ground truth: for tests and ``bench/grasp.py``.

Runs a whole daemon in-process on the lockstep clock, asks the manipulator to
``pick`` (search, approach, grasp) or ``grasp`` (from where the robot stands),
waits for the ``manipulation`` result, then keeps the sim running for
``carry_check`` seconds of sim time and reads the simulator's ground truth —
which the robot's own logic never sees. Success is the issue's: the object is
at least :data:`LIFT_SUCCESS` above where it started and still held (touched by
both fingers and nothing else) after the carry check. The verdict the robot
reported is kept beside the truth so a benchmark can count the verification's
confusion matrix.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

from .episode import sim_daemon

#: the object must have risen at least this far (m) to count as lifted
LIFT_SUCCESS = 0.05


@dataclass(frozen=True)
class GraspEpisode:
    target: str
    job: str
    result: str                  # the manipulator's: held | not_held | failed | timeout
    cause: str | None
    reason: str
    attempts: int
    truth_held: bool             # ground truth after the carry check
    rise: float                  # m the target object rose from its start
    sim_time: float
    wall_time: float
    plan_ms: list[float] = field(default_factory=list)
    picture: str | None = None
    events: list[dict] = field(default_factory=list)
    final_joints: dict = field(default_factory=dict)   #: the arm's measured joints after the carry check

    @property
    def success(self) -> bool:
        return self.truth_held and self.rise >= LIFT_SUCCESS


def _nearest_object(truth: Mapping[str, Any], cls: str) -> dict | None:
    robot = truth["robot"]
    objs = [o for o in truth["objects"] if o["class"] == cls]
    return min(objs, key=lambda o: (o["x"] - robot["x"]) ** 2 + (o["y"] - robot["y"]) ** 2, default=None)


def run_grasp_episode(target: str, job: str = "pick", overrides: Mapping[str, Any] | None = None,
                      wall_timeout: float = 900.0, sim_timeout: float = 400.0,
                      carry_check: float = 3.0) -> GraspEpisode:
    """Run one ``pick`` or ``grasp`` of ``target`` in the configured sim world."""
    from ..manipulation.outcome import Cause

    daemon = sim_daemon(overrides, "fetchd-grasp-")
    done = threading.Event()
    results: list[dict] = []
    events: list[dict] = []

    def on_event(ev: dict) -> None:
        if ev.get("kind") == "manipulation":
            events.append(ev)
            if "result" in ev:
                results.append(ev)
                done.set()
    daemon.events.subscribe(on_event)
    daemon.start()
    t0 = time.monotonic()
    timed_out = None
    try:
        truth = daemon.drivers.providers["sim"].truth
        start = truth.to_dict()
        obj = _nearest_object(start, target)
        sim_t0 = start["time"]
        getattr(daemon.manipulator, job)(target)
        while not done.wait(0.25):
            now = truth.to_dict()["time"]
            if time.monotonic() - t0 > wall_timeout:
                timed_out = f"no result in {wall_timeout:g} s of wall time"
            elif now - sim_t0 > sim_timeout:
                timed_out = f"no result in {sim_timeout:g} s of sim time"
            if timed_out:
                daemon.manipulator.cancel(timed_out, cause=Cause.TIMEOUT)
                break
        clock = daemon.robot.clock
        end = clock.now() + carry_check
        while clock.now() < end and time.monotonic() - t0 < wall_timeout + 60:
            time.sleep(0.05)   # the lockstep clock runs on the daemon's threads; we only watch it
        final = truth.to_dict()
        joints = daemon.manipulator.readings()[0].as_dict()
    finally:
        daemon.shutdown()
    ev = results[0] if results else {"result": "timeout", "cause": "timeout", "reason": "no result"}
    if timed_out:
        ev = {**ev, "result": "timeout", "cause": "timeout", "reason": timed_out}
    rise, held = 0.0, False
    if obj is not None:
        after = next((o for o in final["objects"] if o["name"] == obj["name"]), obj)
        rise = after["z"] - obj["z"]
        held = final["held"] == obj["name"]
    plan_ms = [a["plan"]["timing"]["total_ms"] for a in ev.get("attempts", []) if a.get("plan")]
    return GraspEpisode(target, job, ev["result"], ev.get("cause"), ev.get("reason", ""),
                        len(ev.get("attempts", [])), held, rise, float(ev.get("sim_time", float("nan"))),
                        time.monotonic() - t0, plan_ms, ev.get("picture"), events, joints)
