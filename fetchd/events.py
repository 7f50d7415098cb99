"""A thread-safe publish/subscribe bus for daemon events.

The control loop, perception and navigation publish events (state changes,
faults, loop statistics, detections) from their own threads; socket clients
that called ``subscribe`` receive them as JSON-RPC notifications. Publishing
must never block or fail the publisher (the control loop publishes), so
subscribers are plain callbacks that must themselves be non-blocking (the
socket server hands each event to its asyncio loop with
``call_soon_threadsafe``).

A callback that raises is logged (the first failure with its traceback, later
ones counted, with a warning at 10, 100, 1000... failures) and stays
subscribed: dropping it would silently end, for the rest of the process's
life, whatever it does — the socket's event delivery or systemd's ``STATUS=``
line — because of one bad event.

:data:`EVENT_KINDS` is the one list of kinds that exist; ``subscribe`` accepts
only these, and publishing another kind logs a warning (once per kind).
"""

from __future__ import annotations

import logging
import threading
from typing import Any, Callable

log = logging.getLogger(__name__)

Event = dict[str, Any]

#: Every event kind, with who publishes it.
EVENT_KINDS: tuple[str, ...] = (
    "state",        # Robot: idle/moving/estop/fault/stopping changes, with the reason
    "health",       # Robot: a device's health changed
    "fault",        # Robot: a fault latched (device and reason)
    "estop",        # Robot: the e-stop latched or was reset
    "loop",         # Daemon: control-loop statistics every daemon.event_interval
    "detection",    # PerceptionWorker: an object, tag or face seen (with its position), or an
                    # object's estimate withdrawn (refuted: its spot was seen empty)
    "navigation",   # Navigator: a job started, progressed, reached or failed
    "manipulation", # Manipulator: a grasp/pick/place/release/arm_pose started, progressed or ended
    "mission",      # MissionRunner: a fetch mission's phase changed, a recovery, or a job queued/ended
    "overflow",     # RpcServer: this client missed N events (sent whatever it subscribed to)
)


class EventBus:
    """Fan-out of event dicts (each has a ``kind``) to subscriber callbacks."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._subs: dict[int, Callable[[Event], None]] = {}
        self._failures: dict[int, int] = {}   # token -> how often that callback raised
        self._failed_total = 0
        self._unknown: set[str] = set()       # kinds not in EVENT_KINDS already warned about
        self._next = 0

    def subscribe(self, callback: Callable[[Event], None]) -> Callable[[], None]:
        """Register ``callback``; returns a function that unsubscribes it."""
        with self._lock:
            token = self._next
            self._next += 1
            self._subs[token] = callback

        def unsubscribe() -> None:
            with self._lock:
                self._subs.pop(token, None)
                self._failures.pop(token, None)
        return unsubscribe

    def publish(self, kind: str, **data: Any) -> None:
        """Deliver ``{"kind": kind, **data}`` to every subscriber, never raising.

        A subscriber that raises keeps its subscription (see the module docstring).
        """
        if kind not in EVENT_KINDS and kind not in self._unknown:
            with self._lock:
                self._unknown.add(kind)
            log.warning("event kind %r is not in fetchd.events.EVENT_KINDS; clients cannot "
                        "subscribe to it by name", kind)
        event = {"kind": kind, **data}
        with self._lock:
            subs = list(self._subs.items())
        for token, callback in subs:
            try:
                callback(event)
            except Exception:
                self._failed(token, callback, kind)

    def _failed(self, token: int, callback: Callable[[Event], None], kind: str) -> None:
        with self._lock:
            n = self._failures[token] = self._failures.get(token, 0) + 1
            self._failed_total += 1
        name = getattr(callback, "__qualname__", None) or repr(callback)
        if n == 1:
            log.exception("event subscriber %s failed on a %r event; it stays subscribed, "
                          "further failures are counted", name, kind)
        elif _power_of_ten(n):
            log.warning("event subscriber %s has now failed %d times (latest on a %r event)",
                        name, n, kind)

    @property
    def failures(self) -> int:
        """How often subscriber callbacks have raised since the bus was made."""
        with self._lock:
            return self._failed_total

    @property
    def subscriber_count(self) -> int:
        with self._lock:
            return len(self._subs)


def _power_of_ten(n: int) -> bool:
    while n % 10 == 0:
        n //= 10
    return n == 1
