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

An approach to a person in mapped mode is a :class:`~.person_search.PersonSearch`
(several navigator jobs: explore, go to look-outs at the people seen, look,
close in); its navigation and detection events are handed to the mission
thread as :class:`Deferred` calls, since the navigator publishes while holding
its lock and must not be called back from inside an event.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Any, Callable

from ..errors import FetchdError
from ..manipulation.outcome import ObjectLost
from ..targets import Kind, Target
from . import actions as A
from . import inputs as I
from .person_search import PersonSearch

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Deferred:
    """A call the runner makes on the mission thread (queued with the machine's inputs)."""

    fn: Callable[[], None]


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
        self._search: PersonSearch | None = None            # the running person search, if any
        #: pictures (maps, grasp pictures) the current job's effects produced, for its report
        self.pictures: list[str] = []
        #: the current job's person searches, for its report (where it looked, and why it moved on)
        self.searches: list[PersonSearch] = []

    # -- actions ------------------------------------------------------------------------
    def run(self, action) -> None:
        try:
            self._run(action)
        except (FetchdError, ValueError) as exc:
            seq = getattr(action, "seq", None)
            log.warning("mission: %s refused: %s", type(action).__name__, exc)
            if seq is not None:
                lost = isinstance(exc, ObjectLost)
                self.feed(I.EffectRefused(seq, str(exc), lost=lost, where=self.position() if lost else None))

    def _run(self, a) -> None:
        if isinstance(a, A.StartApproach):
            self._arm_nav(None)
            if Target.parse(a.target).kind is Kind.PERSON and a.mode == "mapped":
                search = PersonSearch(self.navigator, lambda: self.robot.pose, a.target, a.mode,
                                      lambda: self.perception.best(a.target) is not None)
                self.searches.append(search)
                search.start(list((self.perception.status() or {}).get("targets") or ()))
                with self._lock:
                    self._search = search
            else:
                self.navigator.approach(a.target, a.mode, near=a.near, avoid=a.avoid)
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
        elif isinstance(a, A.Withdraw):
            withdraw = getattr(self.perception, "withdraw", None)
            if withdraw is not None:
                withdraw(a.target, a.why)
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

    def object_lost(self) -> str | None:
        """Why the carried object is no longer in the hand (the manipulator's fingers' gap test,
        :meth:`~fetchd.manipulation.manipulator.Manipulator.ensure_still_held`), or None while it
        is held; the manipulator then forgets it."""
        try:
            self.manipulator.ensure_still_held("on the way")
        except ObjectLost as exc:
            return str(exc)
        return None

    def position(self) -> tuple[float, float]:
        """The robot's position (world x, y): where a dropped object is to be looked for."""
        pose = self.robot.pose
        return (pose.x, pose.y)

    def person_wanted(self) -> bool:
        """Whether a person search runs (face recognition is then wanted at full rate)."""
        return self._search is not None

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
            if value is None:
                self._search = None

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
            search = self._search
            if search is not None and (name == "person" or name.startswith("person:")):
                self.feed(Deferred(lambda: self._search_call(search, None, lambda: search.on_detection(ev))))
            if name.startswith("person:") and ev.get("name") != "unknown":
                pos = ev.get("world") or ev.get("position")
                self.feed(I.FaceRecognised(name.split(":", 1)[1],
                                           None if not pos else (float(pos[0]), float(pos[1]))))

    def _search_call(self, search: PersonSearch, seq: int | None, call: Callable[[], None]) -> None:
        """On the mission thread: ``call`` into ``search`` if it still runs; a request it makes
        that raises is the refusal of the approach it serves."""
        with self._lock:
            armed = self._nav
            if self._search is not search or armed is None or (seq is not None and armed[0] != seq):
                return
        try:
            call()
        except (FetchdError, ValueError) as exc:
            log.warning("mission: person search refused: %s", exc)
            self._arm_nav(None)
            self.feed(I.EffectRefused(armed[0], str(exc)))

    def _on_navigation(self, ev: dict) -> None:
        with self._lock:
            armed = self._nav
            search = self._search
        if armed is None:
            return
        seq, target = armed
        if search is not None:
            if search.replacing:      # the result of a job the search's own request replaced
                return
            self.feed(Deferred(lambda: self._search_call(search, seq, lambda: self._searched(search, seq, ev))))
            return
        self._nav_event(seq, target, ev)

    def _searched(self, search: PersonSearch, seq: int, ev: dict) -> None:
        """A navigation event of a person search, on the mission thread."""
        if ev.get("state") == "fallback":
            if search.on_fallback():
                self.feed(I.NavFallback(seq, str(ev.get("reason", ""))))
            return
        if "result" not in ev:
            if ev.get("state") == "progress":
                search.on_progress()
            return
        final = search.on_result(ev)
        if final is not None:
            self._nav_event(seq, search.target, dict(final))

    def _nav_event(self, seq: int, target: str, ev: dict) -> None:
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
            self.feed(I.ManipResult.from_event(seq, ev, self.position()))
        except ValueError as exc:
            self.feed(I.ManipResult(seq, "failed", "error", f"{ev.get('reason', '')} ({exc})"))
