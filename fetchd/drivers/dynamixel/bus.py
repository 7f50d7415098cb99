"""One Dynamixel bus shared by the arm and the head: the SDK on its own paced I/O thread.

Why a thread of its own: every SDK call blocks on the wire (an absent servo
costs a whole reply timeout) and the SDK is not thread-safe, so the control
loop must never call it. Devices only exchange plain data with the bus under a
short lock -- goals in, readings and health out -- and the thread does, once
per tick: expire deadlines (each servo held where it can stop), one GroupSyncWrite of every
goal, one GroupSyncRead of the state block, and at a lower rate a read of the
Hardware Error Status.

The SDK's traps, each handled here explicitly:

* one missing id fails the whole GroupSyncRead and ``getData`` then returns 0
  silently: every result code is checked, ``isAvailable`` too, and a failed
  sync read is followed by per-id reads that name the servo at fault; a servo
  that times out is left out of the sync read (so the others keep their rate)
  and pinged again every ``retry_period``;
* an absent id costs a reply timeout (tens of ms): that is why the diagnosis
  is once per failure, not once per tick;
* the SDK busy-polls: :class:`~.port.LockedPort` waits in ``select`` instead,
  and the thread paces itself on ``rate_hz``.

Bytes from the wire are never trusted: short replies, implausible positions
and exceptions inside the SDK are counted in :class:`BusStats` and never end
the thread. A port that vanishes (unplugged) is reported, and reopened every
``retry_period``; on success the servos are set up again, holding where they are.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
import contextlib
from typing import Callable, ContextManager, Iterable, Mapping

from dynamixel_sdk import (COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncRead, GroupSyncWrite,
                           PacketHandler)

from ...clock import Clock
from ...errors import DriverError
from ..types import FaultCode
from . import control_table as ct
from .port import PORT_ERRORS, LockedPort
from .servo import Reading, ServoSpec, ServoState

log = logging.getLogger(__name__)

PROTOCOL = 2.0
#: how often a set-up exchange is tried before open() gives up on a servo
SETUP_ATTEMPTS = 3


@dataclass
class BusStats:
    """What the wire has done so far: the counters tests and the harness assert on."""

    ticks: int = 0
    sync_writes: int = 0
    sync_reads: int = 0
    sync_read_failures: int = 0
    id_read_failures: int = 0
    rejected_replies: int = 0      # well framed but implausible or short
    write_failures: int = 0
    port_errors: int = 0
    reconnects: int = 0
    thread_errors: int = 0


@dataclass(frozen=True)
class BusTiming:
    """How the bus paces and times out (from the ``[dynamixel]`` section)."""

    rate_hz: float = 100.0
    reply_timeout: float = 0.034
    retry_period: float = 0.5
    error_poll_period: float = 0.1
    stale_after: float = 0.25


class DynamixelBus:
    """The port, the SDK objects and the I/O thread; devices attach and detach their servos."""

    def __init__(self, port: str, baudrate: int, clock: Clock, timing: BusTiming = BusTiming(),
                 tick_guard: Callable[[], ContextManager] | None = None) -> None:
        self.port_name = port
        #: entered around each I/O tick, before the wire is taken; a harness whose emulator shares this
        #: process uses it to keep ticks apart from work that would starve the emulator's replies
        #: (default: nothing). One that waits must stop waiting once ``running`` is False.
        self.tick_guard = tick_guard or contextlib.nullcontext
        self.baudrate = baudrate
        self.clock = clock
        self.timing = timing
        self.stats = BusStats()
        self._ph = PacketHandler(PROTOCOL)
        self._port: LockedPort | None = None
        self._port_error = ""
        self._servos: dict[int, ServoState] = {}
        self._owners: dict[str, tuple[int, ...]] = {}
        self._lock = threading.Lock()          # the shared state: held for assignments only
        self._io = threading.RLock()           # the wire: held by whoever talks to the SDK
        self._lifecycle = threading.Lock()     # attach / detach / close, one at a time
        self._wake = threading.Event()
        self._ticked = threading.Condition()
        self._running = False
        self._thread: threading.Thread | None = None
        self._members: tuple[int, ...] = ()
        self._reader: GroupSyncRead | None = None
        self._next_error_poll = 0.0
        self._next_reopen = 0.0

    # -- what devices call (never touch the wire) -----------------------------------------------

    def command(self, goals: Mapping[int, float], deadline: float, hold: Iterable[int] = ()) -> None:
        """Drive servos to ``goals`` (rad) until ``deadline``; servos in ``hold`` stop where they are
        if they were moving on an older command (and keep their goal if already holding)."""
        now = self.clock.now()
        with self._lock:
            for sid, rad in goals.items():
                s = self._servos[sid]
                s.aim(ct.rad_to_ticks(rad), deadline)
            for sid in hold:
                s = self._servos[sid]
                if s.deadline is not None:
                    s.hold(now)

    def hold(self, ids: Iterable[int]) -> None:
        """Bring the servos to rest where they can stop (:meth:`ServoState.hold`), written on the next
        tick. Never raises."""
        now = self.clock.now()
        with self._lock:
            for sid in ids:
                s = self._servos.get(sid)
                if s is not None:
                    s.hold(now)
        self._wake.set()

    def readings(self, ids: Iterable[int]) -> list[Reading]:
        with self._lock:
            return [self._servos[sid].reading for sid in ids]

    def problem(self, ids: Iterable[int]) -> tuple[FaultCode, str] | None:
        """The worst thing wrong with the port or any of ``ids`` (causes before symptoms), or None."""
        now = self.clock.now()
        found = []
        with self._lock:
            if self._port_error:
                return FaultCode.DEVICE_ERROR, self._port_error
            for sid in ids:
                s = self._servos.get(sid)
                if s is None:
                    return FaultCode.DEVICE_ERROR, f"servo id {sid} is not attached to the bus"
                p = s.problem(now, self.timing.stale_after)
                if p is not None:
                    found.append(p)
        if not found:
            return None
        _, code, reason = min(found, key=lambda p: p[0])
        return code, reason

    # -- lifecycle ------------------------------------------------------------------------------

    def attach(self, owner: str, specs: Iterable[ServoSpec]) -> None:
        """Open the port if needed, set the servos up (position mode, profiles, goal = present,
        torque on) and start reading them. DriverError naming the servo and the cause on failure."""
        specs = tuple(specs)
        with self._lifecycle:
            if owner in self._owners:
                raise DriverError(f"dynamixel: {owner} is already attached to {self.port_name}")
            clash = [s.servo_id for s in specs if s.servo_id in self._servos]
            if clash:
                raise DriverError(f"dynamixel: servo id(s) {clash} are already in use on {self.port_name}")
            if self._port is None:
                self._open_port()
            try:
                with self._io:
                    if self._port_error:
                        raise DriverError(f"dynamixel {owner}: {self._port_error}")
                    try:
                        states = self._set_up(specs)
                    except PORT_ERRORS as exc:
                        raise DriverError(f"dynamixel {owner}: serial port {self.port_name} failed "
                                          f"while setting the servos up: {exc}") from exc
            except BaseException:
                if not self._owners:
                    self._shut_down()
                raise
            with self._lock:
                self._servos.update({st.spec.servo_id: st for st in states})
                self._owners[owner] = tuple(s.servo_id for s in specs)
            if not self._running:
                self._start_thread()

    def detach(self, owner: str) -> None:
        """Hold and torque off ``owner``'s servos; close the port after the last one. Never raises."""
        with self._lifecycle:
            ids = self._owners.pop(owner, ())
            if not ids:
                return
            try:
                with self._io:
                    if self._port is not None and not self._port_error:
                        for sid in ids:
                            self._torque_off(self._servos[sid])
            except Exception:
                log.exception("dynamixel: releasing %s's servos failed", owner)
            with self._lock:
                for sid in ids:
                    self._servos.pop(sid, None)
            if not self._owners:
                self._shut_down()

    def close(self) -> None:
        """Detach everyone and release the port. Idempotent; never raises."""
        for owner in list(self._owners):
            self.detach(owner)
        with self._lifecycle:
            self._shut_down()

    def wake(self) -> None:
        """Start the next I/O tick now instead of at the paced time (a lockstep harness keeping
        the bus in step with simulated time). Never touches the wire itself; never raises."""
        self._wake.set()

    def wait_ticks(self, n: int = 1, timeout: float = 5.0) -> bool:
        """Block until ``n`` more I/O ticks have completed (False if ``timeout`` s of real time pass).

        For tests and the harness: "the bus has written and read since I acted" without
        guessing a sleep.
        """
        with self._ticked:
            target = self.stats.ticks + n
            return self._ticked.wait_for(lambda: self.stats.ticks >= target or not self._running,
                                         timeout) and self.stats.ticks >= target

    @property
    def is_open(self) -> bool:
        return self._port is not None

    @property
    def running(self) -> bool:
        """True while the I/O thread is meant to run (False from the moment the bus shuts down):
        a ``tick_guard`` that waits stops waiting when this turns False."""
        return self._running

    # -- port and thread ------------------------------------------------------------------------

    def _open_port(self) -> None:
        port = LockedPort(self.port_name, self.timing.reply_timeout)
        port.open(self.baudrate)
        self._port = port
        self._port_error = ""

    def _start_thread(self) -> None:
        self._running = True
        self._wake.clear()
        self._thread = threading.Thread(target=self._run, name=f"dynamixel {self.port_name}", daemon=True)
        self._thread.start()

    def _shut_down(self) -> None:
        self._running = False
        self._wake.set()
        with self._ticked:
            self._ticked.notify_all()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)
        with self._io:
            if self._port is not None:
                self._port.close()
            self._port = None
            self._reader = None
            self._members = ()
            self._port_error = ""

    def _run(self) -> None:
        period = 1.0 / self.timing.rate_hz
        # the wire is real time whatever the daemon clock is, so the thread paces on the host's
        next_tick = time.monotonic()
        while self._running:
            try:
                # the guard first, the wire second: a guard that defers the tick (the harness's) must
                # not keep attach / detach / close waiting for the wire meanwhile
                with self.tick_guard():
                    with self._io:
                        if self._running:
                            self._tick()
            except Exception:
                self.stats.thread_errors += 1
                log.exception("dynamixel: I/O tick failed")
            with self._ticked:
                self._ticked.notify_all()
            next_tick = max(next_tick + period, time.monotonic())
            self._wake.wait(max(0.0, next_tick - time.monotonic()))
            self._wake.clear()

    def _tick(self) -> None:
        self.stats.ticks += 1
        if self._port_error:
            self._try_reopen()
            return
        try:
            self._write_goals()
            self._read_state()
            now = self.clock.now()
            if now >= self._next_error_poll:
                self._next_error_poll = now + self.timing.error_poll_period
                self._read_errors()
            self._retry_missing(now)
        except PORT_ERRORS as exc:
            self._lose_port(exc)

    def _lose_port(self, exc: BaseException) -> None:
        self.stats.port_errors += 1
        with self._lock:
            self._port_error = f"serial port {self.port_name} is gone: {exc}"
        log.error("dynamixel: %s", self._port_error)
        if self._port is not None:
            self._port.close()
        self._next_reopen = self.clock.now() + self.timing.retry_period

    def _try_reopen(self) -> None:
        now = self.clock.now()
        if now < self._next_reopen:
            return
        self._next_reopen = now + self.timing.retry_period
        try:
            port = LockedPort(self.port_name, self.timing.reply_timeout)
            port.open(self.baudrate)
        except DriverError:
            return
        self._port, self._reader, self._members = port, None, ()
        try:
            with self._lock:
                specs = [s.spec for s in self._servos.values()]
            states = self._set_up(specs)
        except (DriverError, *PORT_ERRORS) as exc:
            log.warning("dynamixel: port %s is back but the servos are not: %s", self.port_name, exc)
            port.close()
            return
        with self._lock:
            for st in states:
                self._servos[st.spec.servo_id] = st
            self._port_error = ""
        self.stats.reconnects += 1
        log.info("dynamixel: port %s reopened, servos holding where they are", self.port_name)

    # -- one tick ------------------------------------------------------------------------------

    def _write_goals(self) -> None:
        now = self.clock.now()
        with self._lock:
            for s in self._servos.values():
                if s.deadline is not None and now >= s.deadline:
                    s.hold(now)
            goals = [(sid, s.goal_ticks) for sid, s in self._servos.items()]
        if not goals:
            return
        writer = GroupSyncWrite(self._port, self._ph, *ct.GOAL_POSITION)
        for sid, ticks in goals:
            writer.addParam(sid, list(int(ticks).to_bytes(4, "little")))
        result = writer.txPacket()
        self.stats.sync_writes += 1
        if result != COMM_SUCCESS:
            self.stats.write_failures += 1
            log.warning("dynamixel: goal sync write failed: %s", self._ph.getTxRxResult(result))

    def _read_state(self) -> None:
        with self._lock:
            members = tuple(sid for sid, s in self._servos.items() if not s.missing)
        if not members:
            return
        if members != self._members or self._reader is None:
            self._reader = GroupSyncRead(self._port, self._ph, *ct.STATE_BLOCK)
            for sid in members:
                self._reader.addParam(sid)
            self._members = members
        t0 = self.clock.now()
        result = self._reader.txRxPacket()
        stamp = 0.5 * (t0 + self.clock.now())
        self.stats.sync_reads += 1
        failed = []
        for sid in members:
            parsed = None
            if result == COMM_SUCCESS:
                parsed = self._parse_group(self._reader, sid)
            if parsed is None:
                failed.append(sid)
            else:
                self._store(sid, parsed, stamp)
        if failed:
            self.stats.sync_read_failures += 1
            self._diagnose(failed, result)

    def _diagnose(self, ids: list[int], sync_result: int) -> None:
        """A sync read failed: read the servos one by one to keep the good ones fresh and name the bad."""
        log.debug("dynamixel: sync read failed (%s); reading ids %s one by one",
                  self._ph.getTxRxResult(sync_result), ids)
        for sid in ids:
            t0 = self.clock.now()
            data, result, error = self._ph.readTxRx(self._port, sid, *ct.STATE_BLOCK)
            stamp = 0.5 * (t0 + self.clock.now())
            parsed = self._parse_bytes(data) if result == COMM_SUCCESS else None
            if parsed is not None:
                self._store(sid, parsed, stamp)
                if error & 0x80:
                    self._next_error_poll = 0.0
                continue
            self.stats.id_read_failures += 1
            why = (self._ph.getTxRxResult(result) if result != COMM_SUCCESS
                   else f"a malformed reply ({len(data)} bytes, error byte 0x{error:02x})")
            with self._lock:
                s = self._servos.get(sid)
                if s is None:
                    continue
                s.failures += 1
                s.last_failure = why
                if result == COMM_RX_TIMEOUT:
                    s.missing = why
                    s.retry_at = self.clock.now() + self.timing.retry_period
            log.warning("dynamixel: %s: %s", s.spec.label, why)

    def _retry_missing(self, now: float) -> None:
        """Ping one servo left out of the sync read, if its retry is due; it rejoins if it answers."""
        with self._lock:
            due = [s for s in self._servos.values() if s.missing and now >= s.retry_at]
        if not due:
            return
        s = min(due, key=lambda st: st.retry_at)
        _, result, _ = self._ph.ping(self._port, s.spec.servo_id)
        if result == COMM_SUCCESS:
            # it may have been power-cycled meanwhile (torque off, mode reset): set it up afresh,
            # holding where it is now
            try:
                fresh = self._set_up_one(s.spec)
            except DriverError as exc:
                with self._lock:
                    s.missing = f"it answers again but cannot be set up: {exc}"
                    s.retry_at = self.clock.now() + self.timing.retry_period
                return
            with self._lock:
                if self._servos.get(s.spec.servo_id) is s:
                    self._servos[s.spec.servo_id] = fresh
            log.info("dynamixel: %s answers again", s.spec.label)
        else:
            with self._lock:
                s.retry_at = self.clock.now() + self.timing.retry_period

    def _read_errors(self) -> None:
        with self._lock:
            members = tuple(sid for sid, s in self._servos.items() if not s.missing)
        if not members:
            return
        reader = GroupSyncRead(self._port, self._ph, *ct.HARDWARE_ERROR_STATUS)
        for sid in members:
            reader.addParam(sid)
        result = reader.txRxPacket()
        if result != COMM_SUCCESS:
            return  # the state read names who is missing; try again next poll
        with self._lock:
            for sid in members:
                if reader.isAvailable(sid, *ct.HARDWARE_ERROR_STATUS):
                    try:
                        self._servos[sid].hardware_error = reader.getData(sid, *ct.HARDWARE_ERROR_STATUS)
                    except (IndexError, TypeError):
                        self.stats.rejected_replies += 1

    # -- decoding (the wire is not trusted) ----------------------------------------------------

    def _parse_group(self, reader: GroupSyncRead, sid: int):
        start, size = ct.STATE_BLOCK
        if not reader.isAvailable(sid, start, size):
            return None
        try:
            raw = bytes(reader.getData(sid, start + k, 1) for k in range(size))
        except (IndexError, TypeError, ValueError):
            self.stats.rejected_replies += 1
            return None
        return self._parse_bytes(raw)

    def _parse_bytes(self, data) -> tuple[int, float, float, float, bool] | None:
        start, size = ct.STATE_BLOCK
        if len(data) != size:
            self.stats.rejected_replies += 1
            return None
        raw = bytes(data)

        def field(f: tuple[int, int]) -> int:
            off = f[0] - start
            return int.from_bytes(raw[off:off + f[1]], "little", signed=True)

        ticks = field(ct.PRESENT_POSITION)
        if not -ct.TICKS_PER_REV <= ticks <= 2 * ct.TICKS_PER_REV:
            self.stats.rejected_replies += 1   # not a position a single-turn servo can report
            return None
        return (ticks, ct.ticks_to_rad(ticks), field(ct.PRESENT_VELOCITY) * ct.RAD_S_PER_VEL_UNIT,
                field(ct.PRESENT_CURRENT) * ct.AMP_PER_CURRENT_UNIT, bool(raw[ct.MOVING[0] - start]))

    def _store(self, sid: int, parsed, stamp: float) -> None:
        ticks, pos, vel, cur, moving = parsed
        with self._lock:
            s = self._servos.get(sid)
            if s is not None:
                s.present_ticks = ticks
                s.reading = Reading(pos, vel, cur, moving, stamp)
                s.failures = 0

    # -- setting servos up and down (caller holds self._io) -----------------------------------

    def _set_up(self, specs: Iterable[ServoSpec]) -> list[ServoState]:
        done: list[ServoState] = []
        try:
            for spec in specs:
                done.append(self._set_up_one(spec))
        except BaseException:
            for st in done:
                self._torque_off(st)
            raise
        return done

    def _set_up_one(self, spec: ServoSpec) -> ServoState:
        ph, port, sid = self._ph, self._port, spec.servo_id
        _, result, error = self._retrying(lambda: ph.ping(port, sid))
        self._check(spec, "ping", result, error, alert_ok=True)
        bits, result, error = self._retrying(lambda: ph.read1ByteTxRx(port, sid, ct.HARDWARE_ERROR_STATUS[0]))
        self._check(spec, "read Hardware Error Status", result, error, alert_ok=True)
        if bits:
            raise DriverError(f"dynamixel {spec.device}: {spec.label} reports a hardware error: "
                              f"{ct.describe_hardware_error(bits)}; reboot or power-cycle it")
        for what, field, value in (
                ("torque off", ct.TORQUE_ENABLE, 0),
                ("set position-control mode", ct.OPERATING_MODE, ct.POSITION_CONTROL),
                ("set Profile Acceleration", ct.PROFILE_ACCELERATION, spec.profile_acceleration),
                ("set Profile Velocity", ct.PROFILE_VELOCITY, spec.profile_velocity)):
            self._check(spec, what, *self._write(sid, field, value))
        t0 = self.clock.now()
        data, result, error = self._retrying(lambda: ph.readTxRx(port, sid, *ct.STATE_BLOCK))
        self._check(spec, "read present state", result, error)
        parsed = self._parse_bytes(data)
        if parsed is None:
            raise DriverError(f"dynamixel {spec.device}: {spec.label} sent an implausible state "
                              f"({bytes(data).hex()})")
        ticks, pos, vel, cur, moving = parsed
        goal = min(ct.MAX_TICK, max(0, ticks))
        self._check(spec, "hold present position", *self._write(sid, ct.GOAL_POSITION, goal))
        self._check(spec, "torque on", *self._write(sid, ct.TORQUE_ENABLE, 1))
        return ServoState(spec, goal, Reading(pos, vel, cur, moving, 0.5 * (t0 + self.clock.now())), ticks)

    def _write(self, sid: int, field: tuple[int, int], value: int) -> tuple[int, int]:
        addr, size = field
        fn = {1: self._ph.write1ByteTxRx, 2: self._ph.write2ByteTxRx, 4: self._ph.write4ByteTxRx}[size]
        return self._retrying(lambda: fn(self._port, sid, addr, value))

    @staticmethod
    def _retrying(call, attempts: int = SETUP_ATTEMPTS):
        """``call()`` again while the exchange itself fails (a lost or garbled reply), at most
        ``attempts`` times; a servo's refusal (error byte) is an answer and is not retried."""
        for _ in range(attempts - 1):
            out = call()
            if out[-2] == COMM_SUCCESS:
                return out
        return call()

    def _torque_off(self, st: ServoState) -> None:
        """Hold where it is, then torque off; failures are logged, never raised."""
        sid = st.spec.servo_id
        try:
            now = self.clock.now()
            with self._lock:
                st.hold(now)
                goal = st.goal_ticks
            for what, (result, error) in (
                    ("hold", self._ph.write4ByteTxRx(self._port, sid, ct.GOAL_POSITION[0], goal)),
                    ("torque off", self._ph.write1ByteTxRx(self._port, sid, ct.TORQUE_ENABLE[0], 0))):
                if result != COMM_SUCCESS or error & 0x7F:
                    log.warning("dynamixel: %s: %s failed: %s %s", st.spec.label, what,
                                self._ph.getTxRxResult(result), self._ph.getRxPacketError(error))
        except PORT_ERRORS as exc:
            log.warning("dynamixel: %s: torque off failed, the port is gone: %s", st.spec.label, exc)

    def _check(self, spec: ServoSpec, what: str, result: int, error: int, alert_ok: bool = False) -> None:
        if result != COMM_SUCCESS:
            raise DriverError(f"dynamixel {spec.device}: {spec.label} on {self.port_name}: {what} failed: "
                              f"{self._ph.getTxRxResult(result)}")
        bad = error & (0x7F if alert_ok else 0xFF)
        if bad:
            raise DriverError(f"dynamixel {spec.device}: {spec.label} on {self.port_name}: {what} refused: "
                              f"{self._ph.getRxPacketError(bad)} (error byte 0x{error:02x})")
