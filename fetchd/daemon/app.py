"""The daemon's lifecycle: open drivers, run the loop, serve the socket, shut down cleanly.

Start-up order matters for safety and for systemd: the instance lock comes
first (a second daemon on the same socket exits before it touches a device),
then drivers are opened (a failure there aborts start-up with the driver's own
message and nothing moves), then the control loop and stall watchdog start,
and only after the loop's first tick do the sockets accept commands and
READY=1 go to systemd. Shutdown reverses it: motion refused and zeroed at once
(:meth:`Daemon.begin_shutdown`, called from the signal handler), STOPPING=1,
loop stopped, sockets closed, drivers closed; every step is bounded by one
shared budget, so SIGTERM exits within two seconds whatever a device does (a
perception thread blocked on a silent camera is a daemon thread and is left
behind, not waited for).
"""

from __future__ import annotations

import gc
import logging
import socket
from pathlib import Path
import threading
from typing import Any, Mapping

from ..clock import Clock, MonotonicClock
from ..drivers.registry import DriverSet
from ..errors import FetchdError
from ..events import EventBus
from ..control.robot import Robot
from ..perception.pose_buffer import PoseBuffer
from ..perception.worker import PerceptionWorker
from .methods import MethodTable, robot_methods
from .manip_methods import register_manipulation
from .mission_methods import register_mission
from .mission_setup import make_mission
from .nav_methods import register_navigation
from .perception_setup import make_perception
from ..navigation import astar
from ..localisation import correlative
from ..manipulation.manipulator import Manipulator
from ..mission.runner import MissionRunner
from ..navigation.navigator import Navigator
from .estop_server import EstopServer
from .instance import InstanceLock, estop_socket_path, lock_path
from .server import RpcServer
from .systemd import Notifier, watchdog_interval

log = logging.getLogger(__name__)

START_TIMEOUT = 5.0  # seconds of wall time for the loop's first tick after the drivers open
#: wall seconds the whole shutdown may take before the process exits regardless
SHUTDOWN_BUDGET = 1.0


class Daemon:
    """One fetchd process: drivers + robot + socket server + systemd notifications."""

    def __init__(self, config: Mapping[str, Any], *, clock: Clock | None = None,
                 notifier: Notifier | None = None, listen_socket: socket.socket | None = None,
                 wall_clock: Clock | None = None) -> None:
        self.config = config
        self.events = EventBus()
        self.notifier = notifier if notifier is not None else Notifier.from_environ(unset=True)
        self._clock = clock
        self._watchdog_clock = wall_clock  # None: the Robot picks (wall time, or sim time when lockstep)
        self._wall = wall_clock or MonotonicClock()
        self._listen_socket = listen_socket
        self.drivers: DriverSet | None = None
        self.perception: PerceptionWorker | None = None
        self.navigator: Navigator | None = None
        self.manipulator: Manipulator | None = None
        self.mission: MissionRunner | None = None
        self.poses: PoseBuffer | None = None
        self.robot: Robot | None = None
        self.server: RpcServer | None = None
        self.estop_server: EstopServer | None = None
        self.lock = InstanceLock(lock_path(config))
        self.methods = MethodTable()
        self._shutting_down = threading.Event()
        self._stats_stop = threading.Event()
        self._stats_thread: threading.Thread | None = None
        self._unsubscribe = None
        self._closed = False

    # -- start ---------------------------------------------------------------
    def start(self) -> None:
        """Bring the daemon up; raises FetchdError (after cleaning up) if anything fails."""
        try:
            self._start()
        except BaseException:
            self.shutdown()
            raise

    def _start(self) -> None:
        # before any driver is even built: a second daemon must not touch the hardware
        self.lock.acquire()
        self.drivers = DriverSet(self.config, self._clock)
        log.info("drivers: %s", ", ".join(f"{k}={v}" for k, v in self.drivers.choice.items()))
        self.drivers.open()
        self.robot = Robot(self.config, self.drivers, self.events, wall_clock=self._watchdog_clock)
        interval = watchdog_interval(unset=True)
        if interval:
            self.robot.tick_hooks.append(self._make_watchdog_pinger(interval / 2.0))
        self._unsubscribe = self.events.subscribe(self._on_event)
        self.poses = PoseBuffer(frame=self.robot.map_frame)
        self.robot.tick_hooks.append(lambda now: self.poses.add(self.robot.odometry))
        self.perception = make_perception(self.config, self.drivers, self.poses, self.events)
        # compile the planner now (seconds on a cold numba cache, holding the GIL), not on the
        # first plan with the control loop running and the robot moving
        log.info("A* planner ready in %.2f s", astar.warm_up())
        log.info("scan matching ready in %.2f s", correlative.warm_up())
        self.robot.start()
        if not self.robot.wait_running(START_TIMEOUT):
            raise FetchdError(f"the control loop did not tick within {START_TIMEOUT} s of start-up"
                              + (f": {self.robot.loop.error}" if self.robot.loop.error else ""))
        self.perception.start()
        robot_methods(self.robot, self.methods)
        self.robot.status_extras["perception"] = self.perception.status
        self.navigator = Navigator(self.config, self.robot, self.perception, self.poses, self.events,
                                   Path(self.config["daemon"]["state_dir"]) / "maps",
                                   description=self.drivers.description)
        self.navigator.start()
        self.robot.stop_hooks.append(self.navigator.cancel)
        self.robot.status_extras["navigation"] = self.navigator.status
        register_navigation(self.methods, self.navigator, self._detector_names, self.perception)
        self.manipulator = Manipulator(self.config, self.robot, self.perception, self.navigator, self.events,
                                       Path(self.config["daemon"]["state_dir"]) / "maps",
                                       description=self.drivers.description)
        self.manipulator.start()
        self.robot.stop_hooks.append(self.manipulator.cancel)
        self.robot.status_extras["manipulation"] = self.manipulator.status
        register_manipulation(self.methods, self.manipulator, self._detector_names, self.perception)
        self.mission = make_mission(self.config, self.robot, self.navigator, self.manipulator, self.perception,
                                    self.events, self._detector_names)
        self.mission.start()
        self.robot.status_extras["mission"] = self.mission.status
        register_mission(self.methods, self.mission, self.navigator, self.manipulator)
        for name, func in self.drivers.rpc_methods().items():
            # a driver's own methods (sim truth, fault injection) reach past the safety layer's
            # view of the world: admin only
            self.methods.register(name, func, role="admin")
        self.server = RpcServer(self.config, self.methods, self.events,
                                listen_socket=self._listen_socket)
        self.server.start()
        self.estop_server = EstopServer(
            estop_socket_path(self.config), self.methods, self.server.policy,
            realtime_priority=self.config["control"]["realtime_priority"]).start()
        self.robot.status_extras["estop_socket"] = lambda: {
            "path": self.estop_server.path, "served": self.estop_server.served}
        self._stats_thread = threading.Thread(target=self._publish_stats, name="fetchd-stats",
                                              daemon=True)
        self._stats_thread.start()
        self.notifier.status(f"state: {self.robot.state}")
        # everything start-up built (modules, models, compiled code: gtsam, scipy, onnxruntime,
        # numba) moves to the collector's permanent generation, so a full collection later never
        # walks it: without this a gen-2 pass over that heap held the interpreter for ~0.1 s,
        # in the control loop's and the e-stop's way
        gc.freeze()
        self.notifier.ready()
        log.info("fetchd ready on %s (loop %.0f Hz)", self.server.address,
                 self.config["control"]["rate_hz"])

    def _detector_names(self) -> tuple[str, ...]:
        detector = self.perception.detector if self.perception is not None else None
        return tuple(getattr(detector, "names", ())) if detector is not None else ()

    def _make_watchdog_pinger(self, every: float):
        """WATCHDOG=1 from the loop thread itself, so only a ticking loop keeps systemd happy."""
        last = [-float("inf")]

        def ping(_now: float) -> None:
            t = self._wall.now()
            if t - last[0] >= every:
                last[0] = t
                self.notifier.watchdog()
        return ping

    def _on_event(self, event: dict) -> None:
        if event.get("kind") == "state":
            reason = event.get("reason") or ""
            # state events arrive on the loop thread: never block it on systemd
            self.notifier.status(f"state: {event['state']}" + (f" ({reason})" if reason else ""),
                                 wait=False)

    def _publish_stats(self) -> None:
        interval = self.config["daemon"]["event_interval"]
        while not self._stats_stop.wait(interval):
            if self.robot is not None:
                self.events.publish("loop", **self.robot.loop.stats.to_dict())

    # -- stop ----------------------------------------------------------------
    def begin_shutdown(self, reason: str = "shutting down") -> None:
        """From now on refuse every motion and job command and zero the base.

        Safe to call from a signal handler (it sets flags and stores a zero
        command; nothing blocks), so no ``drive`` slips in between SIGTERM and
        the main thread getting round to :meth:`shutdown`.
        """
        self._shutting_down.set()
        self.methods.refuse_motion(reason)
        if self.robot is not None:
            self.robot.refuse_motion(reason)

    def shutdown(self) -> None:
        """Idempotent, bounded shutdown: refuse motion, STOPPING=1, zero, loop, sockets, drivers."""
        if self._closed:
            return
        self._closed = True
        self.begin_shutdown()
        deadline = self._wall.now() + SHUTDOWN_BUDGET

        def left(share: float = 1.0) -> float:
            return max(0.05, (deadline - self._wall.now()) * share)

        self.notifier.stopping()
        self._stats_stop.set()
        if self.mission is not None:
            self.mission.stop(left(0.1))   # no new effects; a running job stays unfinished in the journal
        if self.robot is not None:
            self.robot.shutdown()       # zero command and loop stopped before anything slow
        if self.navigator is not None:
            self.navigator.stop(left(0.2))
        if self.manipulator is not None:
            self.manipulator.stop(left(0.1))
        if self.perception is not None:
            # a short grace only: a perception thread blocked on a silent camera is a daemon
            # thread, and closing the camera below ends its read
            self.perception.stop(left(0.1))
        if self.estop_server is not None:
            self.estop_server.stop(left(0.2))
        if self.server is not None:
            self.server.stop(left(0.5))
        if self.drivers is not None:
            self.drivers.close()
        if self._unsubscribe is not None:
            self._unsubscribe()
        if self._stats_thread is not None:
            self._stats_thread.join(left(0.2))
        self.lock.release()
        log.info("fetchd stopped")
