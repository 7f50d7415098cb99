"""The mission runner: one fetch at a time, a bounded queue behind it, every step journalled.

Requests (``fetch``, ``command``, ``listen``) become validated
:class:`~.command.Command`\\ s before anything moves; a command that does not
parse or names something the robot does not know is refused with the parser's
error, and nothing starts. An accepted command becomes a journal job and, when
the robot is free, a mission: the pure machine (:mod:`.machine`) on the
runner's own thread, fed the inputs :class:`~.effects.Effects` makes of the
daemon's events, a ``Tick`` every ``TICK_S`` for the timeouts, and the user's
``cancel``/``resume``/``release``. Each step's actions are journalled (off the
control loop's thread: a commit costs milliseconds) and then executed.

At start-up every job the journal holds as unfinished — the daemon was killed
in the middle of it — is marked ``interrupted`` and reported, never resumed:
a robot must not start moving on its own after a restart.
"""

from __future__ import annotations

import collections
import logging
import math
import queue
import threading
from pathlib import Path
from typing import Any, Callable, Mapping

from ..errors import CommandRejected, FetchdError
from . import inputs as I
from . import machine
from .command import Command, Destination, ParseError
from .effects import Deferred, Effects
from .journal import Journal, default_path
from .report import write_report

log = logging.getLogger(__name__)

#: seconds between the ticks that check the machine's timeouts
TICK_S = 0.25


class MissionRunner:
    """Owns the mission thread, the queue of accepted commands and the journal."""

    def __init__(self, config: Mapping[str, Any], robot, navigator, manipulator, perception, events,
                 state_dir: str | Path, vocabulary: Callable[[], Any], say: Callable[[str], None],
                 listener: Callable[[Any], Any] | None = None) -> None:
        self.config = config
        self.robot = robot
        self.navigator = navigator
        self.events = events
        self.clock = robot.clock
        self.state_dir = Path(state_dir)
        self.vocabulary = vocabulary
        self.listener = listener
        self.queue_size = int(config["mission"]["queue_size"])
        self.journal = Journal(default_path(self.state_dir))
        self.interrupted = self.journal.mark_interrupted()
        for job in self.interrupted:
            log.warning("mission: job %d was interrupted (the daemon stopped during it); it is not "
                        "resumed", job)
            self._report(job)
        self._inputs: queue.Queue = queue.Queue()
        self.effects = Effects(navigator, manipulator, robot, perception, events, self._inputs.put, say)
        self._pending: collections.deque = collections.deque()
        self._lock = threading.Lock()
        self.state: machine.MissionState | None = None
        self.last: dict | None = None
        self.last_job: int | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._unsubscribe = events.subscribe(self.effects.on_event)

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="fetchd-mission", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self._inputs.put(None)
        if self._thread is not None:
            self._thread.join(timeout)
        self._unsubscribe()
        self.journal.close()

    # -- requests (any thread) ---------------------------------------------------------------
    def fetch(self, obj: str, to: str | None = None) -> dict:
        """``fetch {object, to}``: ``to`` is home (default), a person's name, ``person:NAME``,
        ``tag:ID`` or a bin's name."""
        vocab = self.vocabulary()
        try:
            cmd = Command.fetch(obj, Destination.from_text(to or "")).validate(vocab)
        except ParseError as exc:
            raise CommandRejected(f"fetch refused ({exc.code.value}): {exc}") from None
        return self.submit(cmd, source="fetch")

    def command(self, text: str) -> dict:
        """``command {text}``: the words a person would say, parsed and validated."""
        vocab = self.vocabulary()
        heard = self._listener(vocab, typed=True).text(text)
        return self._accept(heard, vocab, source="text", transcript=text)

    def listen(self, seconds: float | None = None, wav: str | None = None) -> dict:
        """Record (or read a WAV), transcribe, parse and validate; then as :meth:`command`."""
        if seconds is not None and not (isinstance(seconds, (int, float)) and math.isfinite(seconds)
                                        and 0.5 <= seconds <= 60):
            raise CommandRejected(f"listen seconds {seconds!r}: must be between 0.5 and 60")
        if wav is not None and not Path(wav).is_file():
            raise CommandRejected(f"no such WAV file: {wav}")
        vocab = self.vocabulary()
        listener = self._listener(vocab, typed=False)
        try:
            heard = listener.wav(wav) if wav is not None else listener.microphone(seconds)
        except FetchdError as exc:          # no microphone, an unreadable WAV, a backend failure
            raise CommandRejected(f"listen failed: {exc}") from None
        out = self._accept(heard, vocab, source="voice", transcript=heard.text)
        return {**out, "transcript": heard.transcript.to_dict() if heard.transcript else None}

    def _listener(self, vocab, typed: bool):
        if self.listener is None:
            if typed:       # typing needs no recogniser: the offline parser alone
                from ..speech.listen import Listener
                return Listener(self.config, vocab)
            raise CommandRejected("listening is off: no speech backend (install the 'speech' extra)")
        return self.listener(vocab)

    def _accept(self, heard, vocab, source: str, transcript: str | None) -> dict:
        if heard.error is not None:
            exc = heard.error
            said = f"heard {heard.text!r}: " if source == "voice" else ""
            raise CommandRejected(f"{said}command refused ({exc.code.value}): {exc}")
        try:
            cmd = heard.command.validate(vocab)
        except ParseError as exc:
            raise CommandRejected(f"command refused ({exc.code.value}): {exc}") from None
        return self.submit(cmd, source=source, transcript=transcript)

    def submit(self, cmd: Command, source: str, transcript: str | None = None) -> dict:
        """Journal ``cmd`` as a job and run it now, or queue it behind the running one."""
        with self._lock:
            busy = self.state is not None and not self.state.terminal
            if busy and len(self._pending) >= self.queue_size:
                raise CommandRejected(f"the mission queue is full ({self.queue_size} waiting, "
                                      "mission.queue_size); cancel one or wait")
            # created/finished are wall time (the journal's default): the mission clock is the
            # sim's in the simulator, meaningless as a date in `fetchctl jobs`
            job = self.journal.start_job({**cmd.to_dict(), "source": source, "transcript": transcript})
            self._pending.append((job, cmd))
        self._inputs.put(("wake",))
        log.info("mission: job %d accepted (%s): %s", job, source, cmd.describe())
        self.events.publish("mission", state="queued", job=job, command=cmd.to_dict(),
                            position=len(self._pending))
        return {"job": job, "command": cmd.to_dict(), "says": cmd.describe(), "queued": busy}

    def cancel(self, reason: str = "") -> dict:
        with self._lock:
            dropped = [job for job, _ in self._pending]
            self._pending.clear()
        for job in dropped:
            self.journal.finish(job, {"result": "cancelled", "cause": "cancelled",
                                      "reason": "cancelled while queued", "phase": "LISTEN"})
        self._inputs.put(I.Cancel(reason))
        return {"cancelled_queued": dropped, **self.status()}

    def resume(self) -> dict:
        self._inputs.put(I.Resume())
        return self.status()

    def release(self) -> dict:
        self._inputs.put(I.ReleaseRequest())
        return self.status()

    def awaiting_release(self) -> bool:
        s = self.state
        return s is not None and not s.terminal and s.phase.value == "DELIVER"

    def active(self) -> bool:
        s = self.state
        return s is not None and not s.terminal

    def status(self) -> dict:
        s = self.state
        return {"mission": None if s is None else s.to_dict(), "queued": [j for j, _ in list(self._pending)],
                "last": self.last, "interrupted": list(self.interrupted)}

    def jobs(self, limit: int = 20) -> list[dict]:
        return self.journal.jobs(limit)

    # -- the mission thread --------------------------------------------------------------------
    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                inp = self._inputs.get(timeout=TICK_S)
            except queue.Empty:
                inp = I.Tick()
            if inp is None:
                break
            try:
                if isinstance(inp, tuple):      # a wake-up: start the next job if idle
                    self._start_next()
                elif isinstance(inp, Deferred):  # the effects' work for the mission thread
                    inp.fn()
                else:
                    self._step(inp)
                    if isinstance(inp, I.Tick):
                        self._watch_held()
                        self._start_next()
            except Exception:
                log.exception("mission step failed; stopping the mission")
                self._abort("internal error in the mission runner")

    def _watch_held(self) -> None:
        """On the way to the destination, once a tick: is the object still in the hand? A drop
        noticed only at the delivery wasted the rest of the trip (a 600 s search for a person
        with the banana on the floor behind, simulator)."""
        if self.state is None or not machine.carrying(self.state):
            return
        why = self.effects.object_lost()
        if why is not None:
            self._step(I.ObjectLost(why, self.effects.position()))

    def _start_next(self) -> None:
        with self._lock:
            if (self.state is not None and not self.state.terminal) or not self._pending:
                return
            job, cmd = self._pending.popleft()
        now = self.clock.now()
        self.effects.pictures, self.effects.searches = [], []
        state, actions = machine.start(job, self.config, now)
        self._apply(state, actions)
        mode = self.config["navigation"]["mode"]
        self._step(I.CommandAccepted(I.MissionCommand.from_mapping(cmd), self.robot.pose, mode))

    def _step(self, inp) -> None:
        state = self.state
        if state is None or state.terminal:
            return
        state, actions = machine.step(state, inp, self.clock.now())
        self._apply(state, actions)

    def _apply(self, state, actions) -> None:
        self.state = state
        self.journal.record(actions)
        for action in actions:
            self.effects.run(action)
        if state.terminal and state.outcome is not None and self.last_job != state.job:
            self.last_job = state.job
            self.last = {"job": state.job, **state.outcome.to_dict()}
            log.info("mission: job %d %s (%s): %s", state.job, state.outcome.result.value,
                     state.outcome.cause.value, state.outcome.reason)
            self._report(state.job)
            self._inputs.put(("wake",))

    def _abort(self, reason: str) -> None:
        self.effects.stop_all()
        s = self.state
        if s is not None and not s.terminal:
            self._step(I.Cancel(reason))

    def _report(self, job: int) -> None:
        try:
            path = write_report(self.state_dir, self.journal.job(job), list(self.effects.pictures),
                                person_searches=[s.to_dict() for s in self.effects.searches])
            log.info("mission: job %d report %s", job, path)
            self.events.publish("mission", state="report", job=job, report=str(path))
        except Exception:
            log.exception("could not write the report of mission job %d", job)
