"""A thread-safe publish/subscribe bus for daemon events.

The control loop, perception and navigation publish events (state changes,
faults, loop statistics, detections) from their own threads; socket clients
that called ``subscribe`` receive them as JSON-RPC notifications. Publishing
must never block or fail the publisher (the control loop publishes), so
subscribers are plain callbacks that must themselves be non-blocking (the
socket server hands each event to its asyncio loop with
``call_soon_threadsafe``), and a callback that raises is dropped.
"""

from __future__ import annotations

import logging
import threading
from typing import Any, Callable

log = logging.getLogger(__name__)

Event = dict[str, Any]


class EventBus:
    """Fan-out of event dicts (each has a ``kind``) to subscriber callbacks."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._subs: dict[int, Callable[[Event], None]] = {}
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
        return unsubscribe

    def publish(self, kind: str, **data: Any) -> None:
        """Deliver ``{"kind": kind, **data}`` to every subscriber, never raising."""
        event = {"kind": kind, **data}
        with self._lock:
            subs = list(self._subs.items())
        for token, callback in subs:
            try:
                callback(event)
            except Exception:
                log.exception("event subscriber failed; dropping it")
                with self._lock:
                    self._subs.pop(token, None)

    @property
    def subscriber_count(self) -> int:
        with self._lock:
            return len(self._subs)
