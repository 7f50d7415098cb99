"""The Robot: devices, motion safety and the control loop, behind one thread-safe API.

Everything that moves the robot goes through here: the socket's ``drive``,
later navigation and manipulation. Requests from any thread are validated and
stored by :class:`~fetchd.control.safety.MotionSafety`; only the control
loop's thread talks to the base. Each tick the loop reads odometry, polls
device health at its own lower rate, computes the safe output and sends it to
the base with a short deadline (so a base whose loop dies stops on its own),
and publishes state changes and faults on the event bus.

Device health is the driver's ``health()`` or, when that is milder, the loop's
own stale-data verdict (:mod:`.freshness`); a ``health`` event goes out when a
device's state changes. ``reset_estop`` releases the latches only once every
faulted device passes a check; a stall is checked by a short commanded probe
that this loop runs (:mod:`.reset` and :mod:`.probe`).
"""

from __future__ import annotations

import logging
import math
import threading
from typing import Any, Callable, Mapping

from ..clock import Clock
from ..drivers.interfaces import DEVICE_KINDS
from ..drivers.registry import DriverSet
from ..drivers.types import FaultCode, Health, HealthState, JointLimit, Odometry, Pose2D
from ..errors import CommandRejected
from ..events import EventBus
from .freshness import StaleBudgets, newest_readings
from .joints import JointSlots, check_targets
from .loop import ControlLoop
from .map_frame import MapFrame
from .probe import ProbeSettings, ResetProbe
from .reset import ResetMixin
from .realtime import enter_realtime, set_switch_interval
from .safety import Limits, MotionSafety
from .watchdog import StallWatchdog

log = logging.getLogger(__name__)


class Robot(ResetMixin):
    """Owns the driver set, the loop, safety and the stall watchdog."""

    def __init__(self, config: Mapping[str, Any], drivers: DriverSet, events: EventBus | None = None,
                 clock: Clock | None = None, wall_clock: Clock | None = None) -> None:
        self.config = config
        self.drivers = drivers
        self.clock = clock or drivers.clock
        self.events = events or EventBus()
        ctl = config["control"]
        self.command_timeout = float(ctl["command_timeout"])
        self.safety = MotionSafety(Limits.from_config(config), self.command_timeout)
        self.joints = JointSlots(float(ctl["joint_command_timeout"]))
        self.loop = ControlLoop(self.clock, ctl["rate_hz"], self._tick,
                                on_thread_start=lambda: enter_realtime(ctl["realtime_priority"]))
        # On a lockstep clock the loop *is* the world: when it stops, sim time stops and
        # nothing moves, so the watchdog measures on that clock (a frame hold or a slow
        # render pausing the loop is not a stall). On the robot it measures wall time.
        if wall_clock is None and not self.clock.realtime:
            wall_clock = self.clock
        self.watchdog = StallWatchdog(ctl["stall_timeout"], self._on_stall, wall_clock)
        self._health_period = 1.0 / ctl["health_rate_hz"]
        self._next_health = -math.inf
        self._health: dict[str, Health] = {k: Health.ok() for k in DEVICE_KINDS}
        self.stale = StaleBudgets.from_config(ctl)
        self.probe_settings = ProbeSettings.from_config(config)
        #: wall seconds reset_estop waits for a stall probe before giving up on it
        self.probe_wait = max(2.0, 10.0 * self.probe_settings.duration)
        self._probe: ResetProbe | None = None
        self._probe_lock = threading.Lock()
        #: devices whose latched fault was a stall (FaultCode.needs_probe) since the last reset
        self._needs_probe: set[str] = set()
        self._odom = Odometry(Pose2D(), 0.0, 0.0, self.clock.now())
        #: map <- odom correction localisation maintains; identity while nothing localises
        self.map_frame = MapFrame()
        self._last_now: float | None = None
        self._output = (0.0, 0.0)
        self._state = "starting"
        self._stopping = False
        self._refusal: str | None = None   # set by refuse_motion(): why motion is refused for good
        self._state_lock = threading.Lock()
        #: callables run at the end of every tick with ``now`` (e.g. the systemd watchdog ping)
        self.tick_hooks: list[Callable[[float], None]] = []
        #: extra blocks for ``status`` (name -> callable returning a dict), e.g. perception
        self.status_extras: dict[str, Callable[[], dict]] = {}
        #: called by stop() and estop(): whatever commands motion on its own (the navigator)
        #: must stand down too, or it would drive again on its next cycle
        self.stop_hooks: list[Callable[[], None]] = []
        # held from "compute the output" to "send it", and by estop/stall from "latch" to
        # "stop every driver", so a latch can never be overtaken by a stale command
        self._send_lock = threading.Lock()

    # -- lifecycle ----------------------------------------------------------------
    def start(self) -> None:
        """Start the loop and the stall watchdog (drivers must already be open)."""
        set_switch_interval(self.config["control"]["switch_interval_ms"])
        self.loop.start()
        self.watchdog.start()

    def wait_running(self, timeout: float) -> bool:
        """True once the loop has completed its first tick."""
        return self.loop.first_tick.wait(timeout)

    def shutdown(self) -> None:
        """Command zero, stop the loop and watchdog. Drivers are closed by the owner."""
        self._stopping = True
        self.stop()
        self._set_state("stopping", "shutting down")
        self.watchdog.stop()
        self.loop.stop()
        try:
            base = self.drivers["base"]
            base.set_velocity(0.0, 0.0, self.clock.now())
        except Exception:
            log.exception("zero command at shutdown failed")
        self.drivers.stop_all()

    # -- commands (any thread) ------------------------------------------------
    def drive(self, linear: float, angular: float, duration: float | None = None,
              source: str = "rpc") -> dict:
        """Validate and start a timed base motion; raises CommandRejected with the reason."""
        self._check_accepting()
        cmd = self.safety.submit(linear, angular, duration, self.clock.now(), source)
        return {"linear": cmd.linear, "angular": cmd.angular, "deadline": cmd.deadline,
                "duration": cmd.deadline - self.clock.now()}

    def move_head(self, pan: float, tilt: float, duration: float | None = None,
                  source: str = "rpc") -> dict:
        """Point the head; the move must finish within ``duration`` (default: the joint timeout)."""
        targets = check_targets("head", {"pan": pan, "tilt": tilt}, self.drivers["head"].limits)
        return self._put_joints("head", targets, duration, source)

    def move_arm(self, targets: Mapping[str, float], duration: float | None = None,
                 source: str = "rpc") -> dict:
        """Move named arm joints (radians); unnamed joints hold."""
        checked = check_targets("arm", targets, self.drivers["arm"].limits)
        return self._put_joints("arm", checked, duration, source)

    def set_gripper(self, aperture: float, duration: float | None = None, source: str = "rpc") -> dict:
        """Open or close the gripper to ``aperture`` metres between the fingers."""
        lo, hi = self.drivers["arm"].gripper_range
        checked = check_targets("gripper", {"aperture": aperture},
                                {"aperture": JointLimit(lo, hi, math.inf)})
        return self._put_joints("gripper", checked, duration, source)

    def _put_joints(self, device: str, targets: dict, duration: float | None, source: str) -> dict:
        duration = self.joints.check_duration(duration)
        self._check_accepting()
        self.safety.check_can_move()
        cmd = self.joints.put(device, targets, self.clock.now() + duration, source)
        return {"device": device, "targets": cmd.targets, "deadline": cmd.deadline}

    def refuse_motion(self, reason: str = "shutting down") -> None:
        """Refuse every motion command from now on and zero the base (signal-handler safe:
        a flag and a stored zero command, no waiting)."""
        self._refusal = reason
        self._stopping = True
        self.safety.stop()
        self.joints.clear()

    def _check_accepting(self) -> None:
        if self._refusal is not None:
            raise CommandRejected(f"{self._refusal}: no motion is accepted")
        if not self.loop.first_tick.is_set() or self._stopping:
            raise CommandRejected(f"the robot is not accepting motion (state {self._state})")
        if self.loop.dead:
            raise CommandRejected(f"the control loop is not running ({self.loop.error}); "
                                  f"restart fetchd")

    def stop_base(self) -> None:
        """Zero the base from the next tick; head and arm commands carry on (the navigator's stop)."""
        self.safety.stop()

    def stop(self) -> None:
        """Stop everything that moves, including jobs that command motion on their own."""
        self.safety.stop()
        self.joints.clear()
        self._abort_probe("stop requested")
        self._run_stop_hooks()

    def estop(self, reason: str = "e-stop requested") -> None:
        with self._send_lock:
            self.safety.estop(reason)
            self.joints.clear()
            self.drivers.stop_all()
        self._run_stop_hooks()
        self.events.publish("estop", latched=True, reason=reason)
        self._set_state("estop", reason)

    def _run_stop_hooks(self) -> None:
        for hook in list(self.stop_hooks):
            try:
                hook()
            except Exception:
                log.exception("stop hook failed")

    # -- queries (any thread) -------------------------------------------------
    @property
    def state(self) -> str:
        return self._state

    @property
    def odometry(self) -> Odometry:
        """What the wheels say (drifts); :attr:`pose` is where the robot is on the map."""
        return self._odom

    @property
    def pose(self) -> Pose2D:
        """The robot's pose on the map: odometry corrected by localisation (:attr:`map_frame`)."""
        return self.map_frame.to_map(self._odom.pose)

    def status(self) -> dict:
        odom = self._odom
        v, w = self._output
        cmd = self.safety.active(self.clock.now())
        return {
            "state": self._state,
            "health": {k: h.to_dict() for k, h in self._health.items()},
            "drivers": dict(self.drivers.choice),
            "pose": self.map_frame.to_map(odom.pose).to_dict(),
            "odometry": odom.pose.to_dict(),
            "velocity": {"linear": v, "angular": w},
            "command": None if cmd is None else {
                "linear": cmd.linear, "angular": cmd.angular,
                "remaining": max(0.0, cmd.deadline - self.clock.now()), "source": cmd.source},
            "loop": self.loop.stats.to_dict(max_age=0.1),
            "estop": {"latched": self.safety.estop_reason is not None,
                      "reason": self.safety.estop_reason},
            "fault": self.safety.fault_reason,
            "clock": {"time": self.clock.now(), "lockstep": not self.clock.realtime},
            **{name: fn() for name, fn in list(self.status_extras.items())},
        }

    # -- the loop (loop thread only) --------------------------------------------
    def _tick(self, now: float) -> None:
        dt = self.loop.period if self._last_now is None else now - self._last_now
        self._last_now = now
        self.watchdog.kick()
        self._read_odometry()
        if now >= self._next_health:
            self._next_health = now + self._health_period
            self._poll_health(now)
        with self._send_lock:
            v, w = self.safety.output(now, dt)
            cmd = self.safety.active(now)
            deadline = now + 2 * self.loop.period
            if cmd is not None:
                deadline = min(deadline, cmd.deadline)
            probed = self._probe_step(now, dt)   # a reset's stall probe drives past the latch
            if probed is not None:
                (v, w), deadline = probed
            try:
                self.drivers["base"].set_velocity(v, w, deadline)
                self._output = (v, w)
            except Exception as exc:
                failure = f"command failed: {exc}"
            else:
                failure = None
        if failure:
            self._fault("base", failure)
        self._forward_joints(now)
        self._probe_finish(now)
        self._update_state(now)
        for hook in self.tick_hooks:
            hook(now)

    def _forward_joints(self, now: float) -> None:
        """Send live head/arm/gripper commands with a two-tick driver deadline."""
        if self.safety.estop_reason is not None or self.safety.fault_reason is not None:
            self.joints.clear()
            return
        short = now + 2 * self.loop.period
        for device, send in (
                ("head", lambda c, d: self.drivers["head"].set_target(c.targets["pan"], c.targets["tilt"], d)),
                ("arm", lambda c, d: self.drivers["arm"].set_joint_targets(c.targets, d)),
                ("gripper", lambda c, d: self.drivers["arm"].set_gripper(c.targets["aperture"], d))):
            cmd = self.joints.live(device, now)
            if cmd is None:
                continue
            try:
                send(cmd, min(short, cmd.deadline))
            except Exception as exc:
                self._fault("head" if device == "head" else "arm", f"{device} command failed: {exc}")

    def _read_odometry(self) -> None:
        try:
            odom = self.drivers["base"].odometry()
        except Exception as exc:
            self._fault("base", f"odometry read failed: {exc}")
            return
        values = (odom.pose.x, odom.pose.y, odom.pose.theta, odom.linear, odom.angular, odom.stamp)
        if not all(isinstance(x, (int, float)) and math.isfinite(x) for x in values):
            self._fault("base", f"odometry is not finite: {odom}", FaultCode.NONFINITE)
            return
        self._odom = odom

    def _poll_health(self, now: float | None = None) -> None:
        """Each device's health, or a stale-data FAULT of the loop's own when the driver's is
        milder; an event only when the state (ok/degraded/fault) changes, not its reason text."""
        now = self.clock.now() if now is None else now
        for kind, device in self.drivers.devices.items():
            try:
                health = device.health()
            except Exception as exc:
                health = Health(HealthState.FAULT, f"health() raised: {exc}", FaultCode.DEVICE_ERROR)
            if health.state is not HealthState.FAULT:
                health = self._freshness(kind, device, now) or health
            previous = self._health[kind]
            self._health[kind] = health   # status shows the current reason
            if health.state is not previous.state:
                self.events.publish("health", device=kind, **health.to_dict(),
                                    previous=previous.state.value)
            if health.state is HealthState.FAULT:
                if health.code.needs_probe:
                    self._needs_probe.add(kind)
                self._fault(kind, health.reason, health.code)

    def _freshness(self, kind: str, device: Any, now: float) -> Health | None:
        """FAULT (stale) if the device's newest data is older than its ``control.stale_*`` budget."""
        try:
            readings = ([("odometry", self._odom.stamp)] if kind == "base"
                        else newest_readings(kind, device))
        except Exception as exc:
            return Health(HealthState.FAULT, f"reading its state failed: {exc}", FaultCode.DEVICE_ERROR)
        for what, stamp in readings:
            stale = self.stale.check(kind, what, stamp, now)
            if stale is not None:
                return stale
        return None

    def _fault(self, device: str, reason: str, code: FaultCode = FaultCode.DEVICE_ERROR) -> None:
        """Anything unexpected stops the robot: latch a fault, stop the device, tell everyone."""
        probe = self._probe
        if probe is not None and not (device in probe.devices and code.needs_probe):
            probe.abort(f"{device}: {reason}")   # only the stall being probed may go on
        text = f"{device}: {reason}"
        if self.safety.fault(text):
            log.error("fault: %s; motion disabled until reset_estop", text)
            self.drivers.stop_all()
            self.events.publish("fault", device=device, reason=reason)

    def _on_stall(self, silent: float) -> None:
        reason = f"control loop stalled: no tick for {silent * 1000:.0f} ms"
        # no _send_lock here: a loop stuck inside a tick may hold it; the latch comes first,
        # so even a tick that resumes afterwards computes zero
        new = self.safety.fault(f"loop: {reason}")
        self._abort_probe(reason)
        self.drivers.stop_all()
        self._run_stop_hooks()
        if new:
            self.events.publish("fault", device="loop", reason=reason)
        self._set_state("fault", reason)

    def _update_state(self, now: float) -> None:
        if self._stopping:
            return
        if self.safety.estop_reason is not None:
            state, reason = "estop", self.safety.estop_reason
        elif self.safety.fault_reason is not None:
            state, reason = "fault", self.safety.fault_reason
        elif self.safety.active(now) is not None or self._output != (0.0, 0.0):
            state, reason = "moving", ""
        else:
            state, reason = "idle", ""
        self._set_state(state, reason)

    def _set_state(self, state: str, reason: str) -> None:
        with self._state_lock:
            previous = self._state
            if previous == state:
                return
            self._state = state
        self.events.publish("state", state=state, previous=previous, reason=reason)
