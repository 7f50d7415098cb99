"""The mission's effects: the machine's actions run against the daemon, its events turned back into inputs.

The machine (:mod:`.machine`) decides; this module acts. Each effect action
carries a ``seq``; the answer to it (a ``navigation`` or ``manipulation``
result event, a grasp's progress) comes back as an input tagged with that
``seq``, so an answer to an effect the mission has moved past is recognised as
stale by the machine. Which job an event belongs to:

* manipulation events carry the job's ``id``; a grasp started here is the first
  job with an id above the manipulator's count before the request;
* navigation results carry no id, but the navigator runs one job at a time: the
  result of a job *this* request replaced arrives inside the request call (it is
  published synchronously), before the new ``seq`` is armed, and is dropped.

A request that raises (busy, e-stop latched, a bad point) is answered at once
with :class:`~.inputs.EffectRefused`. Nothing here blocks on the robot: every
request returns as soon as the job is started.
"""

from __future__ import annotations

import logging
import threading
from typing import Any, Callable

from ..errors import FetchdError
from . import actions as A
from . import inputs as I

log = logging.getLogger(__name__)


class Effects:
    """Runs actions; :meth:`on_event` turns the daemon's events into the inputs that answer them."""

    def __init__(self, navigator, manipulator, robot, perception, events, feed: Callable[[Any], None],
                 say: Callable[[str], None]) -> None:
        self.navigator = navigator
        self.manipulator = manipulator
        self.robot = robot
        self.perception = perception
        self.events = events
        self.feed = feed
        self.say = say
        self._lock = threading.Lock()
        self._nav: tuple[int, str] | None = None          # (seq, target text) awaiting a result
        self._manip: tuple[int, int] | None = None        # (seq, lowest job id that is ours)
        #: pictures (maps, grasp pictures) the current job's effects produced, for its report
        self.pictures: list[str] = []

    # -- actions ------------------------------------------------------------------------
    def run(self, action) -> None:
        try:
            self._run(action)
        except (FetchdError, ValueError) as exc:
            seq = getattr(action, "seq", None)
            log.warning("mission: %s refused: %s", type(action).__name__, exc)
            if seq is not None:
                self.feed(I.EffectRefused(seq, str(exc)))

    def _run(self, a) -> None:
        if isinstance(a, A.StartApproach):
            self._arm_nav(None)
            self.navigator.approach(a.target, a.mode)
            self._arm_nav((a.seq, a.target))
        elif isinstance(a, A.GoTo):
            self._arm_nav(None)
            self.navigator.goto(a.x, a.y)
            self._arm_nav((a.seq, ""))
        elif isinstance(a, A.StartGrasp):
            self._start_manip(a.seq, lambda: self.manipulator.grasp(a.target))
        elif isinstance(a, A.PlaceOnFloor):
            self._start_manip(a.seq, lambda: self.manipulator.place(point=a.point))
        elif isinstance(a, A.PlaceInBin):
            self._start_manip(a.seq, lambda: self.manipulator.place(target=f"tag:{a.tag_id}"))
        elif isinstance(a, A.ArmPose):
            self._start_manip(a.seq, lambda: self.manipulator.arm_pose(a.name))
        elif isinstance(a, A.Release):
            self._start_manip(a.seq, self.manipulator.release)
        elif isinstance(a, A.StopAll):
            self.stop_all()
        elif isinstance(a, A.Say):
            self.say(a.text)
        elif isinstance(a, A.PhaseChanged):
            self.events.publish("mission", **a.event())
        elif isinstance(a, A.Recovery):
            self.events.publish("mission", state="recovery", job=a.job, recovery=a.kind, count=a.count,
                                detail=a.detail)
        else:
            raise TypeError(f"not a mission action: {type(a).__name__}")

    def stop_all(self) -> None:
        """Disarm, then end whatever the mission started (their results are then stale)."""
        self._arm_nav(None)
        with self._lock:
            self._manip = None
        self.navigator.cancel("mission stopped")
        self.manipulator.cancel("mission stopped")
        self.robot.stop_base()

    def _arm_nav(self, value) -> None:
        with self._lock:
            self._nav = value

    def _start_manip(self, seq: int, request: Callable[[], Any]) -> None:
        with self._lock:
            self._manip = (seq, self.manipulator.jobs_started() + 1)
        request()

    # -- events (any thread) --------------------------------------------------------------
    def on_event(self, ev: dict) -> None:
        kind = ev.get("kind")
        if kind == "navigation":
            self._on_navigation(ev)
        elif kind == "manipulation":
            self._on_manipulation(ev)
        elif kind == "estop":
            self.feed(I.EStop(str(ev.get("reason") or "e-stop")) if ev.get("latched") else I.EStopReset())
        elif kind == "detection":
            name = str(ev.get("class", ""))
            if name.startswith("person:"):
                pos = ev.get("position")
                self.feed(I.FaceRecognised(name.split(":", 1)[1],
                                           None if not pos else (float(pos[0]), float(pos[1]))))

    def _on_navigation(self, ev: dict) -> None:
        with self._lock:
            armed = self._nav
        if armed is None:
            return
        seq, target = armed
        if ev.get("state") == "fallback":
            self.feed(I.NavFallback(seq, str(ev.get("reason", ""))))
            return
        if "result" not in ev:
            return
        if ev.get("map"):
            self.pictures.append(str(ev["map"]))
        self._arm_nav(None)
        estimate = None
        best = self.perception.best(target) if target else None
        if best is not None:
            estimate = (float(best.position[0]), float(best.position[1]))
        try:
            self.feed(I.NavResult.from_event(seq, ev, estimate))
        except ValueError as exc:      # an unknown cause: the mission must still hear of it
            self.feed(I.NavResult(seq, False, "error", f"{ev.get('reason', '')} ({exc})", estimate))

    def _on_manipulation(self, ev: dict) -> None:
        with self._lock:
            armed = self._manip
        if armed is None or not isinstance(ev.get("id"), int) or ev["id"] < armed[1]:
            return
        seq = armed[0]
        if ev.get("state") == "progress":
            self.feed(I.ManipProgress(seq, str(ev.get("phase") or "?"), int(ev.get("attempt") or 1)))
            return
        if "result" not in ev:
            return
        if isinstance(ev.get("picture"), str):
            self.pictures.append(ev["picture"])
        with self._lock:
            self._manip = None
        try:
            self.feed(I.ManipResult.from_event(seq, ev))
        except ValueError as exc:
            self.feed(I.ManipResult(seq, "failed", "error", f"{ev.get('reason', '')} ({exc})"))
