"""Scripted scenarios against a live ``hil`` daemon, each judged on what the wires and the world show.

Why over the socket: a scenario is what an operator or the mission does to
the robot -- ``drive``, ``head``, ``arm``, ``approach`` -- so it runs as a
client of the real daemon (every layer included), and judges by the daemon's
own status, the simulator's ground truth (``sim_truth``) and the frames the
emulators took off the wires (``hil_wire``). Times are sim seconds (the
daemon's lockstep clock), so the figures do not depend on the host's speed.

Motion scenarios: ``square`` (a 1 m square closed on odometry; closure error
by truth and by odometry), ``head-sweep`` (five pan/tilt targets; tracking
error), ``arm-reach`` (five arm poses; joint error), ``search`` (approach a
banana in ``home-1``). Fault scenarios are the names of :mod:`.faults`: the
base drives straight, the fault goes in, and the run is judged on the
reaction the fault names; ``--fault NAME`` injects one during a motion
scenario instead. Every fault scenario clears its fault afterwards, resets
the latch and checks that the robot drives again.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any, Callable, Mapping

from ..daemon.client import RemoteError
from .faults import FAULTS, WireFault, fault as lookup_fault
from .report import Report

#: wall seconds any single wait in a scenario may take before it gives up
WALL_LIMIT = 120.0
SQUARE_SIDE = 1.0
ARM_POSES = (
    {"waist": 0.5, "shoulder": -1.2, "elbow": 1.0, "wrist_pitch": 0.6, "wrist_roll": 0.0},
    {"waist": -0.5, "shoulder": -0.9, "elbow": 0.7, "wrist_pitch": 0.8, "wrist_roll": 0.5},
    {"waist": 0.0, "shoulder": -0.5, "elbow": 0.4, "wrist_pitch": 1.0, "wrist_roll": -0.5},
    {"waist": 0.9, "shoulder": -1.5, "elbow": 1.2, "wrist_pitch": 0.3, "wrist_roll": 0.0},
    {"waist": 0.0, "shoulder": -1.85, "elbow": 1.55, "wrist_pitch": 0.8, "wrist_roll": 0.0},
)
#: sim seconds an arm pose may take (the command's duration, if the daemon allows one so long)
ARM_MOVE_S = 5.0
HEAD_TARGETS = ((-1.2, -0.3), (-0.6, 0.2), (0.0, -0.6), (0.6, 0.2), (1.2, -0.3))
JOINT_TOL = 0.05          # rad: a pose is reached when every joint is this close
CLOSURE_TOL_ODOM = 0.05   # m: the square closes on odometry (the loop drives on it)
CLOSURE_TOL_TRUTH = 0.25  # m: truth may drift from odometry by wheel slip and ramps


class HilSession:
    """One connection to a live ``hil`` daemon and the config it runs (for the figures' budgets).

    Why calls are serialised: the :class:`~fetchd.daemon.client.RpcClient` is
    one socket and one read buffer, not thread-safe. Two threads calling on it
    at once each send a request and then read whichever reply comes first; a
    reply with the other's id is skipped as "a reply to something else", so
    one of them waits out its whole timeout for a reply already consumed --
    which looked like the daemon's socket no longer answering (a fault
    scenario's motion thread once asked for the truth on the scenario's own
    connection). A scenario's background threads open connections of their
    own (:func:`_fresh_client`); the lock makes a stray shared call slow, not
    lost.
    """

    def __init__(self, client, config: Mapping[str, Any], socket_path: str | None = None) -> None:
        self.client = client
        self.config = config
        self.socket_path = socket_path
        self.origin: tuple[float, float, float] | None = None
        self._call_lock = threading.Lock()

    def homeward(self) -> float:
        """+1 or -1: the way along the robot's heading back towards where this session first found it
        (so the back-and-forth of many fault scenarios never ends against a wall)."""
        x, y, th = self.truth()
        if self.origin is None:
            self.origin = (x, y, th)
        ahead = (self.origin[0] - x) * math.cos(th) + (self.origin[1] - y) * math.sin(th)
        return 1.0 if ahead >= 0 else -1.0

    def call(self, method: str, params: Any = None) -> Any:
        with self._call_lock:
            return self.client.call(method, params)

    def now(self) -> float:
        return float(self.call("status")["clock"]["time"])

    def truth(self) -> tuple[float, float, float]:
        r = self.call("sim_truth")["robot"]
        return r["x"], r["y"], r["theta"]

    def set_input_vel_frames(self) -> int | None:
        """Set_Input_Vel frames the ODrive emulator has taken (None: no emulated wire, e.g. ``sim``)."""
        try:
            wire = self.call("hil_wire", {"limit": 1})
        except RemoteError:
            return None
        return wire["can"]["received_by_cmd"].get("SET_INPUT_VEL", 0)

    def joints(self) -> dict:
        return self.call("hil_wire", {"limit": 1})["joints"]

    def wait_sim(self, dt: float) -> float:
        """Let ``dt`` sim seconds pass (the daemon's loop moves time); returns the new time."""
        end = self.now() + dt
        give_up = time.monotonic() + WALL_LIMIT
        while (t := self.now()) < end:
            if time.monotonic() > give_up:
                raise TimeoutError(f"sim time did not reach {end:.2f} s within {WALL_LIMIT:.0f} s of wall time")
            time.sleep(0.01)
        return t

    def drive_until(self, linear: float, angular: float, done: Callable[[dict], bool],
                    sim_limit: float, stop: threading.Event | None = None) -> dict:
        """Renew a short drive until ``done(status)`` (or ``sim_limit`` sim s, or ``stop``); then stop."""
        status = self.call("status")
        end = status["clock"]["time"] + sim_limit
        give_up = time.monotonic() + WALL_LIMIT
        try:
            while not done(status):
                if status["clock"]["time"] > end or time.monotonic() > give_up or (stop and stop.is_set()):
                    break
                lin, ang = (linear(status), angular(status)) if callable(linear) else (linear, angular)
                self.call("drive", {"linear": lin, "angular": ang, "duration": 0.3})
                status = self.call("status")
        finally:
            try:
                self.call("stop")
            except RemoteError:
                pass
        return status

    def recover(self, sim_limit: float = 5.0) -> str | None:
        """Reset the latch once every device is healthy again; None, or why it would not.

        A refused reset is followed by an e-stop (every driver's ``stop()``: the ``can`` base
        re-arms an axis whose error has latched on the ODrive) and another try, once per
        sim second, as an operator would.
        """
        give_up = time.monotonic() + WALL_LIMIT
        end = self.now() + sim_limit
        last, next_estop = "", -math.inf
        while time.monotonic() < give_up and (now := self.now()) < end:
            status = self.call("status")
            if status["fault"] is None and not status["estop"]["latched"]:
                return None
            try:
                self.call("reset_estop")
            except RemoteError as exc:
                last = str(exc)
                if now >= next_estop:
                    next_estop = now + 1.0
                    self.call("estop", {"reason": "hil scenario: re-arm after a cleared fault"})
            time.sleep(0.02)
        return last or "the latch did not clear"


# -- motion scenarios ---------------------------------------------------------------------------

def square(s: HilSession, report: Report, stop: threading.Event | None = None) -> None:
    """Drive a 1 m square (four sides, four left turns), closing each leg on odometry."""
    t0 = s.now()
    truth0 = s.truth()
    odom0 = s.call("status")["odometry"]
    frames0 = s.set_input_vel_frames()
    wall0 = time.monotonic()
    for leg in range(4):
        if stop is not None and stop.is_set():
            break
        start = s.call("status")["odometry"]

        def gone(st, start=start):
            o = st["odometry"]
            return math.hypot(o["x"] - start["x"], o["y"] - start["y"])
        s.drive_until(lambda st: min(0.25, max(0.04, 1.2 * (SQUARE_SIDE - gone(st)))), lambda st: 0.0,
                      lambda st: gone(st) >= SQUARE_SIDE - 0.003, 20.0, stop)
        heading = start["theta"] + math.pi / 2

        def left(st):
            return _wrap(heading - st["odometry"]["theta"])
        s.drive_until(lambda st: 0.0, lambda st: math.copysign(min(0.6, max(0.08, 1.5 * abs(left(st)))), left(st)),
                      lambda st: abs(left(st)) < 0.004, 20.0, stop)
    s.wait_sim(0.5)                                # let the ramps settle before measuring
    odom1 = s.call("status")["odometry"]
    truth1 = s.truth()
    t1 = s.now()
    wall = time.monotonic() - wall0
    frames1 = s.set_input_vel_frames()
    frames = None if frames0 is None or frames1 is None else frames1 - frames0
    odom_err = math.hypot(odom1["x"] - odom0["x"], odom1["y"] - odom0["y"])
    truth_err = math.hypot(truth1[0] - truth0[0], truth1[1] - truth0[1])
    report.figures.update(closure_error_odometry_m=odom_err, closure_error_truth_m=truth_err,
                          heading_error_truth_deg=math.degrees(abs(_wrap(truth1[2] - truth0[2]))),
                          sim_time_s=t1 - t0, wall_time_s=wall, real_time_factor=(t1 - t0) / wall,
                          set_input_vel_frames=frames)
    report.check("closes on odometry", odom_err <= CLOSURE_TOL_ODOM,
                 f"{odom_err * 100:.1f} cm from the start by odometry (at most {CLOSURE_TOL_ODOM * 100:.0f} cm)")
    report.check("closes in the world", truth_err <= CLOSURE_TOL_TRUTH,
                 f"{truth_err * 100:.1f} cm from the start by ground truth (at most {CLOSURE_TOL_TRUTH * 100:.0f} cm)")
    if frames is not None:      # against the plain sim driver (the bench's peer) there is no wire
        report.check("drove through the CAN emulator", frames > 100,
                     f"the ODrive emulator took {frames} Set_Input_Vel frames")
    moved = math.hypot(truth1[0] - truth0[0], truth1[1] - truth0[1])
    report.notes.append(f"truth start ({truth0[0]:.3f}, {truth0[1]:.3f}), end ({truth1[0]:.3f}, {truth1[1]:.3f}); "
                        f"moved {moved:.3f} m net")


def head_sweep(s: HilSession, report: Report, stop: threading.Event | None = None) -> None:
    """Point the head at five pan/tilt targets over the serial wire; tracking error by driver and truth."""
    errors, truth_errors, times = [], [], []
    for pan, tilt in HEAD_TARGETS:
        if stop is not None and stop.is_set():
            break
        t0 = s.now()
        s.call("head", {"pan": pan, "tilt": tilt, "duration": 4.0})
        j = _wait_joints(s, lambda j: max(abs(j["driver"]["pan"] - pan), abs(j["driver"]["tilt"] - tilt)) < JOINT_TOL,
                         5.0, stop)
        times.append(s.now() - t0)
        errors.append(max(abs(j["driver"]["pan"] - pan), abs(j["driver"]["tilt"] - tilt)))
        truth_errors.append(max(abs(j["truth"]["pan"] - pan), abs(j["truth"]["tilt"] - tilt)))
    _joint_figures(report, "head", errors, truth_errors, times, len(HEAD_TARGETS))


def arm_reach(s: HilSession, report: Report, stop: threading.Event | None = None) -> None:
    """Move the arm to five poses over the serial wire; the worst joint error of each, by driver and truth."""
    errors, truth_errors, times = [], [], []
    # each pose is one command, as long as the daemon lets one last (control.joint_command_timeout)
    duration = min(ARM_MOVE_S, float(s.config["control"]["joint_command_timeout"]))
    for pose in ARM_POSES:
        if stop is not None and stop.is_set():
            break
        t0 = s.now()
        s.call("arm", {"joints": pose, "duration": duration})

        def err(j, side="driver"):
            return max(abs(j[side][n] - q) for n, q in pose.items())
        j = _wait_joints(s, lambda j: err(j) < JOINT_TOL, duration + 1.0, stop)
        times.append(s.now() - t0)
        errors.append(err(j))
        truth_errors.append(err(j, "truth"))
    _joint_figures(report, "arm", errors, truth_errors, times, len(ARM_POSES))


def search(s: HilSession, report: Report, stop: threading.Event | None = None, target: str = "banana",
           sim_limit: float = 600.0) -> None:
    """Search ``home-1`` for a banana and approach it (the navigator's whole loop, over the wires)."""
    t0 = s.now()
    s.call("approach", {"target": target})
    give_up = time.monotonic() + 30 * 60
    nav = {}
    while time.monotonic() < give_up and s.now() - t0 < sim_limit:
        nav = s.call("navigation")
        if nav.get("job") is None and nav.get("last_result") is not None:
            break
        if stop is not None and stop.is_set():
            s.call("cancel")
            break
        time.sleep(0.5)
    result = nav.get("last_result") or {}
    truth = s.call("sim_truth")
    robot = truth["robot"]
    near = min((math.hypot(o["x"] - robot["x"], o["y"] - robot["y"]) for o in truth["objects"]
                if o["class"] == target), default=math.inf)
    report.figures.update(sim_time_s=s.now() - t0, distance_to_target_m=near, result=result.get("result"))
    report.check("reached", result.get("result") == "reached",
                 f"navigation ended {result.get('result')!r}: {result.get('reason', '')}")
    report.check("next to the target in the world", near <= 1.2, f"the nearest {target} is {near:.2f} m away by truth")


MOTION: dict[str, Callable[..., None]] = {"square": square, "head-sweep": head_sweep, "arm-reach": arm_reach,
                                          "search": search}


def _wait_joints(s: HilSession, done, sim_limit: float, stop) -> dict:
    end = s.now() + sim_limit
    give_up = time.monotonic() + WALL_LIMIT
    while True:
        j = s.joints()
        if done(j) or s.now() > end or time.monotonic() > give_up or (stop is not None and stop.is_set()):
            return j
        time.sleep(0.01)


def _joint_figures(report: Report, what: str, errors, truth_errors, times, wanted: int) -> None:
    worst = max(errors, default=math.inf)
    worst_truth = max(truth_errors, default=math.inf)
    report.figures.update({f"{what}_targets": len(errors), f"{what}_error_max_rad": worst,
                           f"{what}_error_truth_max_rad": worst_truth,
                           f"{what}_settle_s_max": max(times, default=math.nan)})
    report.check(f"{what} reached every target", len(errors) == wanted and worst < JOINT_TOL,
                 f"{len(errors)}/{wanted} targets, worst joint error {worst:.4f} rad by the driver "
                 f"(under {JOINT_TOL} rad)")
    report.check(f"{what} is where the driver says", worst_truth < JOINT_TOL,
                 f"worst joint error {worst_truth:.4f} rad by ground truth")


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


# -- fault scenarios ----------------------------------------------------------------------------

def run_fault(s: HilSession, report: Report, f: WireFault,
              background: Callable[[threading.Event], None] | None = None, warmup: float = 0.6) -> None:
    """Drive (or run ``background``), inject ``f``, judge the reaction it names, clear, recover."""
    rate = float(s.config["control"]["rate_hz"])
    budget = 3.0 / rate + f.timeout(s.config)
    stop = threading.Event()
    motion = threading.Thread(target=background or _drive_straight(s), args=(stop,), daemon=True,
                              name="hil-scenario-motion")
    motion.start()
    try:
        s.wait_sim(warmup)
        injected = s.call("hil_fault", {"action": "inject", "name": f.name})
        t_fault = injected["t"]
        latched_at, reason = _await_latch(s, budget + (2.0 if f.reaction == "tolerated" else 3.0),
                                          tolerate=f.reaction == "tolerated")
        report.figures["fault_at_s"] = t_fault
        wire = s.call("hil_wire", {"since": t_fault - 0.2, "cmd": "Set_Input_Vel"})
        if f.reaction == "tolerated":
            _judge_tolerated(s, report, f, latched_at, reason)
        else:
            _judge_latch(s, report, f, t_fault, latched_at, reason, wire, budget)
    finally:
        stop.set()
        motion.join(timeout=WALL_LIMIT)
    t_clear = s.call("hil_fault", {"action": "clear", "name": f.name})["t"]
    if f.reaction == "latch-silent":
        after = [fr for fr in s.call("hil_wire", {"since": t_clear, "cmd": "Set_Input_Vel"})["can"]["frames"]]
        deadline = time.monotonic() + WALL_LIMIT
        while not after and time.monotonic() < deadline:
            s.wait_sim(0.05)
            after = s.call("hil_wire", {"since": t_clear, "cmd": "Set_Input_Vel"})["can"]["frames"]
        first = after[0]["signals"]["Input_Vel"] if after else None
        report.check("zero command first after the wire recovers", first == 0.0,
                     f"the first Set_Input_Vel after the wire came back was {first!r} rev/s")
    why = s.recover(sim_limit=8.0)
    report.check("recovers after the fault is cleared", why is None,
                 "reset_estop accepted, the robot drives again" if why is None else f"reset refused: {why}")
    if why is None:
        t0 = s.truth()
        s.drive_until(0.15 * s.homeward(), 0.0, lambda st: False, 0.6)
        t1 = s.truth()
        moved = math.hypot(t1[0] - t0[0], t1[1] - t0[1])
        report.check("drives after recovery", moved > 0.02, f"moved {moved * 100:.1f} cm in 0.6 s by truth")


def _drive_straight(s: HilSession) -> Callable[[threading.Event], None]:
    """The motion of a fault scenario, for a thread of its own: it talks only on connections of its own
    (``s``'s is the scenario's); the first leg's direction is found here, on the caller's thread."""
    first = s.homeward()

    def drive(stop: threading.Event) -> None:
        # back and forth at 0.15 m/s: room enough in any world for a fault scenario
        sign = first
        while not stop.is_set():
            try:
                s2 = s.__class__(_fresh_client(s), s.config, s.socket_path)
                with s2.client:
                    s2.drive_until(0.15 * sign, 0.0, lambda st: False, 2.0, stop)
            except RemoteError:
                stop.wait(0.05)      # refused while latched: that is the point
            sign = -sign
    return drive


def _fresh_client(s: HilSession):
    from ..daemon.client import connect
    return connect(s.socket_path, timeout=30.0)


def _await_latch(s: HilSession, sim_window: float, tolerate: bool) -> tuple[float | None, str | None]:
    """(sim time first seen latched, reason), or (None, None) if nothing latched within ``sim_window``."""
    end = s.now() + sim_window
    give_up = time.monotonic() + WALL_LIMIT
    while time.monotonic() < give_up:
        st = s.call("status")
        if st["fault"] is not None:
            return st["clock"]["time"], st["fault"]
        if st["clock"]["time"] >= end:
            return None, None
        time.sleep(0.005)
    return None, None


def _judge_latch(s: HilSession, report: Report, f: WireFault, t_fault: float, latched_at, reason,
                 wire: dict, budget: float) -> None:
    frames = wire["can"]["frames"]
    report.figures["budget_s"] = budget
    if latched_at is None:
        report.check("FAULT latched", False, f"no fault latched within {budget + 3.0:.2f} s of sim time")
        return
    report.figures["latched_by_s"] = latched_at - t_fault
    report.check("FAULT latched", True, f"latched by {latched_at - t_fault:.3f} s after the fault: {reason}")
    devices = f.device.split("|")
    names_device = any(reason.startswith(f"{d}:") for d in devices)
    words = [w for w in f.words if w.lower() in reason.lower()]
    report.check("the reason names the device and the fault", names_device and (words or not f.words),
                 f"reason {reason!r}: device {'/'.join(devices)} {'named' if names_device else 'NOT named'}, "
                 f"fault words {words or 'none of ' + repr(list(f.words))}")
    before = [fr for fr in frames if fr["t"] < t_fault]
    moving = bool(before) and before[-1]["signals"]["Input_Vel"] != 0.0
    report.figures["moving_at_fault"] = moving
    if f.reaction == "latch-silent":
        on_wire = [fr for fr in frames if fr["t"] >= t_fault]
        report.check("nothing reaches the dead wire", not on_wire,
                     f"{len(on_wire)} Set_Input_Vel frames reached the emulator during bus-off")
        return
    zeros = [fr for fr in frames if fr["t"] >= t_fault and fr["signals"]["Input_Vel"] == 0.0]
    if not zeros:
        report.check("zero command on the wire", False, "no zero Set_Input_Vel reached the emulator after the fault")
        return
    dt = zeros[0]["t"] - t_fault
    report.figures["fault_to_zero_s"] = dt
    report.check("zero command on the wire", moving and dt <= budget,
                 f"first zero Set_Input_Vel {dt * 1000:.0f} ms after the fault (goal {budget * 1000:.0f} ms = "
                 f"3 control ticks + {f.timeout_key}){'' if moving else '; the base was NOT moving at the fault'}")
    late = [fr for fr in frames if fr["t"] > latched_at + 3.0 / float(s.config["control"]["rate_hz"])
            and fr["signals"]["Input_Vel"] != 0.0]
    report.check("no motion after the latch", not late,
                 f"{len(late)} non-zero Set_Input_Vel frames after the latch")


def _judge_tolerated(s: HilSession, report: Report, f: WireFault, latched_at, reason) -> None:
    report.check("no FAULT latched", latched_at is None,
                 "the driver rode it out" if latched_at is None else f"latched: {reason}")
    health = s.call("status")["health"]
    bad = {k: h["reason"] for k, h in health.items() if h["state"] != "ok"}
    report.check("every device healthy", not bad, "all ok" if not bad else f"not ok: {bad}")
    serial = s.call("hil_wire", {"limit": 1})["serial"]
    if f.name == "serial-garbage":
        report.figures["garbage_bytes_sent"] = serial["garbage_sent"]
        report.check("the fault was on the wire", serial["garbage_sent"] > 0,
                     f"{serial['garbage_sent']} bytes of line noise sent")
    else:
        report.check("the fault was on the wire", serial["faults"]["latency"] > 0,
                     f"every reply {serial['faults']['latency'] * 1000:.0f} ms late; {serial['replies']} replies")


# -- entry --------------------------------------------------------------------------------------

SCENARIOS = (*MOTION, *FAULTS)


def run(s: HilSession, scenario: str, fault: str | None = None) -> Report:
    """Run ``scenario`` (a motion scenario or a fault name), with ``fault`` injected during it if given."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; scenarios: {', '.join(SCENARIOS)}")
    if fault is not None and scenario not in MOTION:
        raise ValueError(f"--fault goes with a motion scenario ({', '.join(MOTION)}), not with {scenario!r}")
    f = lookup_fault(fault) if fault is not None else (FAULTS.get(scenario))
    report = Report(scenario, f.name if f else None)
    why = s.recover(sim_limit=5.0)
    if why is not None:
        report.check("starts healthy", False, f"the daemon was faulted and would not reset: {why}")
        return report
    if f is None:
        MOTION[scenario](s, report)
        return report
    background = None
    if scenario in MOTION:
        def background(stop: threading.Event) -> None:
            bg = HilSession(_fresh_client(s), s.config, s.socket_path)
            inner = Report(scenario)
            try:
                with bg.client:
                    MOTION[scenario](bg, inner, stop)
            except RemoteError as exc:
                inner.notes.append(f"stopped: {exc}")
            report.notes.append(f"{scenario} under the fault: {'passed' if inner.passed else 'did not pass'} "
                                f"({'; '.join(c.detail for c in inner.checks if not c.passed) or 'all checks met'})")
    run_fault(s, report, f, background)
    return report
