"""One thread for all OpenGL work: the EGL renderer's context belongs to the thread that made it.

pybullet's EGL plugin creates its OpenGL context when it is loaded and makes
it current on *that* thread only; a ``getCameraImage`` (or a body's visual
shapes being uploaded) on any other thread has no current context and crashes
the process (measured: a camera read on a second thread killed the
interpreter). The simulator's camera renders on its reader's thread, which is
not the thread that built the world, so with the EGL renderer every GL-touching
call — loading the plugin, building the world, each render, unloading — is
handed to one long-lived thread and waited for.

The caller keeps holding ``Simulation.lock`` while it waits, so pybullet still
sees one call at a time; the worker never takes that lock itself (what it runs
must not either). With the tiny renderer there is no context, and calls run
inline on the caller's thread.
"""

from __future__ import annotations

import queue
import threading
from typing import Any, Callable


class RenderThread:
    """Runs submitted calls on one dedicated thread (``dedicated``) or inline."""

    def __init__(self, dedicated: bool, name: str = "fetchd-sim-gl") -> None:
        self.dedicated = dedicated
        self._jobs: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None
        if dedicated:
            self._thread = threading.Thread(target=self._serve, name=name, daemon=True)
            self._thread.start()

    def call(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)`` on the GL thread; its result, or its exception re-raised here."""
        if self._thread is None or threading.current_thread() is self._thread:
            return fn(*args, **kwargs)
        if not self._thread.is_alive():
            raise RuntimeError("sim: the render thread has stopped")
        done = threading.Event()
        box: dict[str, Any] = {}
        self._jobs.put((fn, args, kwargs, box, done))
        done.wait()
        if "error" in box:
            raise box["error"]
        return box["value"]

    def _serve(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            fn, args, kwargs, box, done = job
            try:
                box["value"] = fn(*args, **kwargs)
            except BaseException as exc:   # handed back to the caller, who re-raises it
                box["error"] = exc
            finally:
                done.set()

    def stop(self) -> None:
        """Finish queued calls and end the thread; idempotent."""
        if self._thread is not None and self._thread.is_alive():
            self._jobs.put(None)
            if threading.current_thread() is not self._thread:
                self._thread.join(timeout=10.0)
