"""The mission's socket methods: fetch, command, listen, mission, jobs, cancel, resume, release.

``cancel`` and ``release`` already mean something without a mission (cancel
the navigation job; open the gripper). While a mission runs — or waits in the
queue — they go to the mission instead, which stops (or lets go) in the order
its rules say; otherwise they keep their old meaning.
"""

from __future__ import annotations

from typing import Any

from ..errors import CommandRejected, FetchdError
from ..mission.runner import MissionRunner
from .methods import MethodTable, Param


def register_mission(table: MethodTable, runner: MissionRunner, navigator, manipulator) -> None:
    def guarded(fn, *args, **kw) -> Any:
        try:
            return fn(*args, **kw)
        except CommandRejected:
            raise
        except FetchdError as exc:        # a parse, vocabulary or journal error: the caller's to fix
            raise CommandRejected(str(exc)) from None

    def cancel(p: dict) -> Any:
        if runner.active() or runner.status()["queued"]:
            return runner.cancel(p.get("reason") or "cancelled by the user")
        return navigator.cancel()

    def release(p: dict) -> Any:
        if runner.awaiting_release():
            return runner.release()
        return manipulator.release()

    table.register("fetch", lambda p: guarded(runner.fetch, p["object"], p["to"]), [
        Param("object", "string", max=100, doc="the object's class (banana, cup, ...)"),
        Param("to", "string", required=False, nullable=True, max=100,
              doc="home (default), a person's name, person:NAME, tag:ID or a bin's name")],
        doc="fetch an object and deliver it (a mission; queued behind a running one)")
    table.register("command", lambda p: guarded(runner.command, p["text"]), [
        Param("text", "string", max=500, doc='what a person would say: "bring me the banana"')],
        doc="parse a spoken-style command and start the mission it names")
    table.register("listen", lambda p: guarded(runner.listen, p["seconds"], p["wav"]), [
        Param("seconds", "number", required=False, nullable=True, min=0.5, max=60.0,
              doc="longest recording (default speech.record_seconds; stops at silence)"),
        Param("wav", "string", required=False, nullable=True, max=4096,
              doc="a WAV file on the robot to read instead of the microphone")],
        doc="record (or read) a command, transcribe, parse and start its mission")
    table.register("mission", lambda p: runner.status(), [], doc="the current mission and its phase",
                   role="observe")
    table.register("jobs", lambda p: {"jobs": guarded(runner.jobs, p["limit"])}, [
        Param("limit", "integer", required=False, default=20, min=1, max=1000, doc="newest jobs to list")],
        doc="mission history from the journal, newest first", role="observe")
    table.register("cancel", cancel, [
        Param("reason", "string", required=False, nullable=True, max=200, doc="why (for the journal)")],
        doc="cancel the mission (and the queue), or else the navigation job", replace=True)
    table.register("resume", lambda p: runner.resume(), [],
                   doc="go on with a paused mission (after reset_estop when an e-stop paused it)")
    table.register("release", release, [],
                   doc="let go of a held-out object (mission hand-over), or open the gripper", replace=True)
