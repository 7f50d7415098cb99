"""Spoken replies: "Bringing the banana to Alice", "I could not find a cup".

A person who spoke a command is standing there, listening, not watching a log:
the robot should say what it understood and how it ended. Replies go through
a text-to-speech command (``espeak-ng`` by default) run as a subprocess on a
worker thread, so :meth:`Speaker.say` never blocks the caller — the mission
and the control loop must not wait for a sentence to finish — and a slow or
broken TTS only loses replies, never time. When the queue is full the oldest
waiting reply is dropped: the newest news matters most.

The reply texts are made here too (:func:`confirmation`, :func:`refusal`,
:func:`outcome`), so every path that speaks words the same way.
"""

from __future__ import annotations

import logging
import queue
import shlex
import shutil
import subprocess
import threading
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

from ..textsafe import safe_text

if TYPE_CHECKING:
    from ..mission.command import Command, ParseError

log = logging.getLogger(__name__)
#: longest reply spoken (characters); the rest is cut
MAX_REPLY = 200


def confirmation(command: "Command") -> str:
    """What the robot says when it accepts a command: "Bringing the banana to Alice"."""
    d = command.destination
    kind = d.kind.value
    if kind == "tag":
        where = f"in the {d.name}" if d.name else f"at tag {d.id}"
        return f"Putting the {command.object} {where}"
    if kind == "person":
        return f"Bringing the {command.object} to {d.name}"
    return f"Bringing the {command.object} back here"


def refusal(error: "ParseError") -> str:
    """What it says when it cannot take a command: the parser's reason, first sentence only."""
    text = str(error).split(";")[0].split(": ")[0] if error.code.value != "LOW_CONFIDENCE" else \
        "Sorry, I did not catch that. Please say it again"
    return text[:1].upper() + text[1:]


def outcome(command: "Command", result: str, reason: str = "") -> str:
    """What it says when a job ends: "I brought the cup to Bob", "I could not find a cup"."""
    obj = command.object
    if result == "done":
        d = command.destination
        if d.kind.value == "tag":
            return f"I put the {obj} in the {d.name}" if d.name else f"I put the {obj} at tag {d.id}"
        return f"I brought the {obj} to {d.name}" if d.kind.value == "person" else f"Here is the {obj}"
    if result == "not_found":
        return f"I could not find a {obj}"
    if result == "cancelled":
        return "Stopped"
    return f"I could not fetch the {obj}" + (f": {reason}" if reason else "")


class Speaker:
    """Speaks replies through ``command`` on a worker thread; :meth:`say` returns at once.

    ``runner`` runs one argv list to completion (``subprocess.run`` by default;
    tests pass a recorder). With ``command`` empty or its program missing, the
    speaker is disabled and :meth:`say` only logs.
    """

    def __init__(self, command: str | Sequence[str] = "espeak-ng", enabled: bool = True, max_queue: int = 4,
                 runner: Callable[[list[str]], Any] | None = None, timeout: float = 30.0) -> None:
        argv = shlex.split(command) if isinstance(command, str) else list(command)
        self.argv = argv
        self.timeout = timeout
        self._runner = runner or self._run
        self.enabled = bool(enabled and argv and (runner is not None or shutil.which(argv[0])))
        if enabled and argv and not self.enabled:
            log.info("spoken replies off: %s is not installed", argv[0])
        self._queue: queue.Queue[str | None] = queue.Queue(maxsize=max(1, max_queue))
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._closed = False
        self.spoken = 0
        self.dropped = 0

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "Speaker":
        from .. import settings
        s = settings.section(cfg, "speech")
        return cls(s.tts_command, s.replies, s.reply_queue)

    def say(self, text: str) -> bool:
        """Queue ``text`` to be spoken; False if replies are off or closed. Never blocks."""
        # a reply is the command's last argument: one starting with "-" would read as an option
        text = safe_text(" ".join(str(text).split()), MAX_REPLY).lstrip("- ")
        log.info("reply: %s", text)
        if not self.enabled or self._closed or not text:
            return False
        with self._lock:
            while True:
                try:
                    self._queue.put_nowait(text)
                    break
                except queue.Full:
                    try:
                        self._queue.get_nowait()
                        self.dropped += 1
                    except queue.Empty:
                        pass
            if self._thread is None:
                self._thread = threading.Thread(target=self._work, name="fetchd-replies", daemon=True)
                self._thread.start()
        return True

    def _run(self, argv: list[str]) -> None:
        subprocess.run(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       timeout=self.timeout, check=False)

    def _work(self) -> None:
        while True:
            text = self._queue.get()
            if text is None:
                return
            try:
                self._runner(self.argv + [text])
                self.spoken += 1
            except Exception as exc:   # a broken TTS loses the reply, nothing else
                log.warning("spoken reply failed (%s): %s", self.argv[0], exc)

    def close(self, timeout: float = 5.0) -> None:
        """Stop after the reply being spoken (waiting ones are dropped); idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            thread = self._thread
            while True:
                try:
                    self._queue.get_nowait()
                except queue.Empty:
                    break
            if thread is not None:
                self._queue.put_nowait(None)
        if thread is not None:
            thread.join(timeout)
