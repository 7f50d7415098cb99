"""One navigation episode in the simulator, judged on ground truth: for tests and benchmarks.

Runs a whole daemon in-process (drivers, loop, perception, navigator) on the
lockstep clock, asks it to approach a target, waits for the ``navigation``
result and then reads the simulator's ground truth — which the robot's own
logic never sees — for the distance actually achieved and the distance driven.
A run out of time cancels the job with cause ``timeout``, so the episode's
``cause`` is always the navigator's own (:class:`~fetchd.navigation.outcome.Cause`).
"""

from __future__ import annotations

import math
import tempfile
import threading
import time
from dataclasses import dataclass
from typing import Any, Mapping

from ..drivers.types import Pose2D
from ..manipulation.ik import Unreachable
from ..navigation.outcome import Cause
from ..targets import Kind, Target


@dataclass(frozen=True)
class Episode:
    target: str
    mode: str
    result: str            # reached | failed | timeout
    reason: str
    cause: str | None      # the navigation Cause's value; None when reached
    truth_distance: float  # robot centre to the nearest object of the target class, m
    sim_time: float        # s of sim time the job took
    wall_time: float       # s
    driven: float          # m the robot drove (ground truth, sampled)
    map: str | None
    ate_rmse: float = math.nan       # corrected pose vs truth, aligned at the start (m)
    ate_max: float = math.nan
    odom_rmse: float = math.nan      # odometry alone vs truth, the same way
    odom_max: float = math.nan
    unknown_m2: float = math.nan     # unknown floor left inside the mapped hull at the end
    home: str | None = None          # the return home's result (None: not asked)
    home_truth_distance: float = math.nan   # robot centre to where it started, by truth (m)
    localisation: dict | None = None  # the navigator's localisation status at the end
    #: the navigator's progress notes as (sim time since the episode began, job, note), oldest first
    notes: tuple = ()
    #: by truth at the end of the approach: the nearest target object lies where the arm can pick it
    #: top-down once the base turns in place to face it (what a grasp needs of an approach; an object on
    #: a table may be that far in from the edge that the standoff cannot be reached)
    arm_reach: bool = False


def sim_daemon(overrides: Mapping[str, Any] | None = None, prefix: str = "fetchd-sim-"):
    """An in-process daemon (not started) on the sim driver with ``overrides``, its socket and
    state directory (maps, grasp pictures) in a fresh directory under /tmp."""
    from .. import config as config_mod
    from ..daemon.app import Daemon
    from ..daemon.systemd import Notifier

    tmp = tempfile.mkdtemp(prefix=prefix, dir="/tmp")
    over = {k: dict(v) for k, v in (overrides or {}).items()}
    over.setdefault("daemon", {}).update({"socket": f"{tmp}/s.sock", "state_dir": tmp})
    over.setdefault("drivers", {})["default"] = "sim"
    return Daemon(config_mod.load(overrides=over), notifier=Notifier(None))


def run_episode(target: str | None, mode: str = "mapped", overrides: Mapping[str, Any] | None = None,
                wall_timeout: float = 600.0, sim_timeout: float | None = None,
                return_home: bool = False) -> Episode:
    """Run one approach; cancel it after ``wall_timeout`` s of wall time or ``sim_timeout`` s of
    sim time (a budget that does not depend on how loaded the machine is). With
    ``return_home``, a reached approach is followed by ``home`` (the same budgets), judged on
    truth against where the robot started. The trajectory is sampled throughout for the
    localisation's error against truth (:class:`Trajectory`)."""
    daemon = sim_daemon(overrides, "fetchd-ep-")
    done = threading.Event()
    results: list[dict] = []
    notes: list[tuple[float, str, str]] = []
    track = Trajectory()
    clock0: list[float] = []

    def on_event(ev: dict) -> None:
        if ev.get("kind") != "navigation":
            return
        if "result" in ev:
            results.append(ev)
            done.set()
        elif ev.get("note") and clock0:
            notes.append((round(daemon.robot.clock.now() - clock0[0], 1), str(ev.get("job", "")), str(ev["note"])))
    daemon.events.subscribe(on_event)
    daemon.start()
    t0 = time.monotonic()
    home_result, home_distance = None, math.nan
    try:
        truth = daemon.drivers.providers["sim"].truth
        start = truth.to_dict()["robot"]
        clock0.append(daemon.robot.clock.now())
        if target is None:  # the world's first object class, in name order: deterministic per seed
            target = sorted(o["class"] for o in truth.to_dict()["objects"])[0]
        ev, timed_out = _run_job(daemon, truth, lambda: daemon.navigator.approach(target, mode), done, results,
                                 track, wall_timeout, sim_timeout)
        final = truth.to_dict()
        arm_reach = _in_arm_reach(daemon, final, target)
        if return_home and ev["result"] == "reached":
            done.clear()
            results.clear()
            hev, _ = _run_job(daemon, truth, daemon.navigator.go_home, done, results, track,
                              wall_timeout, sim_timeout)
            robot = truth.to_dict()["robot"]
            home_result = hev["result"]
            home_distance = math.hypot(robot["x"] - start["x"], robot["y"] - start["y"])
        loc = daemon.navigator.localisation.status()
    finally:
        daemon.shutdown()
    robot = final["robot"]
    distance = min((math.hypot(x - robot["x"], y - robot["y"]) for x, y in _truth_spots(final, target)),
                   default=math.inf)
    ate, odo = track.errors()
    return Episode(target, mode, ev["result"], ev["reason"], ev.get("cause"), distance,
                   float(ev.get("sim_time", math.nan)), time.monotonic() - t0, track.driven(), ev.get("map"),
                   ate_rmse=ate[0], ate_max=ate[1], odom_rmse=odo[0], odom_max=odo[1],
                   unknown_m2=float(ev.get("unknown_m2", math.nan)), home=home_result,
                   home_truth_distance=home_distance, localisation=loc, notes=tuple(notes), arm_reach=arm_reach)


def _in_arm_reach(daemon, truth: Mapping[str, Any], target: str) -> bool:
    """Whether an object of ``target`` (by truth) is within the arm's top-down reach from the robot's
    true pose once the base turns in place to face it (the grasp's own settling turn)."""
    manipulator, wanted = daemon.manipulator, Target.parse(target)
    if manipulator is None or wanted.kind is not Kind.OBJECT:
        return False
    robot = truth["robot"]
    c, s = math.cos(robot["theta"]), math.sin(robot["theta"])
    for o in truth["objects"]:
        if o["class"] != wanted.name:
            continue
        dx, dy = o["x"] - robot["x"], o["y"] - robot["y"]
        point = (c * dx + s * dy, -s * dx + c * dy, o["z"])
        try:
            hint = manipulator.ik.reposition_hint(point)
        except Unreachable:      # the height itself is out of reach
            continue
        cr, sr = math.cos(-hint.rotate), math.sin(-hint.rotate)
        if manipulator.ik.reachable((cr * point[0] - sr * point[1], sr * point[0] + cr * point[1], point[2])):
            return True
    return False


def _run_job(daemon, truth, start_job, done, results, track, wall_timeout, sim_timeout):
    """Start a navigation job and wait for its result (sampling the trajectory), or time it out."""
    t0 = time.monotonic()
    sim_t0 = truth.to_dict()["time"]
    start_job()
    timed_out = None
    while not done.wait(0.1):
        now = truth.to_dict()
        track.sample(now["robot"], daemon.robot.pose, daemon.robot.odometry.pose)
        if time.monotonic() - t0 > wall_timeout:
            timed_out = f"no result in {wall_timeout:g} s of wall time"
        elif sim_timeout is not None and now["time"] - sim_t0 > sim_timeout:
            timed_out = f"no result in {sim_timeout:g} s of sim time"
        if timed_out:
            daemon.navigator.cancel(timed_out, cause=Cause.TIMEOUT)
            break
    track.sample(truth.to_dict()["robot"], daemon.robot.pose, daemon.robot.odometry.pose)
    ev = results[0] if results else {"result": "timeout", "cause": "timeout",
                                     "reason": f"no result in {wall_timeout} s",
                                     "sim_time": float("nan"), "map": None}
    if timed_out:   # (a result that raced the cancel still counts as out of time)
        ev = {**ev, "result": "timeout", "cause": "timeout", "reason": timed_out}
    return ev, timed_out


class Trajectory:
    """Truth, corrected and odometry poses sampled together, for the absolute trajectory error.

    The estimates live in the odometry frame the robot started in; they are put in
    the truth frame by the one transform that makes the first samples agree (the
    start is known exactly), not by a best fit that would hide a drift.
    """

    def __init__(self) -> None:
        self.truth: list[Pose2D] = []
        self.pose: list[Pose2D] = []
        self.odom: list[Pose2D] = []

    def sample(self, truth: Mapping[str, float], pose: Pose2D, odom: Pose2D) -> None:
        self.truth.append(Pose2D(truth["x"], truth["y"], truth.get("theta", 0.0)))
        self.pose.append(pose)
        self.odom.append(odom)

    def driven(self) -> float:
        return sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in zip(self.truth, self.truth[1:]))

    def errors(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((rmse, max) of the corrected pose, (rmse, max) of odometry), metres."""
        return self._ate(self.pose), self._ate(self.odom)

    def _ate(self, est: list[Pose2D]) -> tuple[float, float]:
        if not est:
            return math.nan, math.nan
        align = self.truth[0].compose(est[0].inverse())
        d = [math.hypot(t.x - p.x, t.y - p.y) for t, p in zip(self.truth, (align.compose(e) for e in est))]
        return math.sqrt(sum(x * x for x in d) / len(d)), max(d)


def _truth_spots(truth: Mapping[str, Any], target: str) -> list[tuple[float, float]]:
    """Where the target really is: objects of the class, the tag of its bin, the person's centre."""
    t = Target.parse(target)
    if t.kind is Kind.TAG:
        return [(b["tag_x"], b["tag_y"]) for b in truth["bins"] if b["tag_id"] == t.tag_id]
    if t.kind is Kind.PERSON:
        return [(p["x"], p["y"]) for p in truth["people"] if p["face"] == t.name]
    return [(o["x"], o["y"]) for o in truth["objects"] if o["class"] == t.name]
