"""A bus of emulated Dynamixel X-series servos on a pseudo-terminal, with wire faults on demand.

The driver opens the pty's slave path (``dynamixel.port``) exactly as it opens
a U2D2 on the robot; this end reads instruction packets from the master,
answers as the servos would (Protocol 2.0: PING, READ, WRITE, SYNC_READ,
SYNC_WRITE, BULK_READ, BULK_WRITE, REBOOT) and moves a :class:`JointPlant`.
Only the far end of the wire is simulated, so the driver's framing, timeouts
and error handling run for real.

Faults a harness or test can inject at any time (:meth:`DynamixelEmulator.set_faults`,
:meth:`unplug`, :meth:`set_hardware_error`): garbage bytes before replies,
corrupted reply CRCs, servos that never answer, added reply latency, the port
closing (unplug), and a latched hardware error (overload, overheating ...),
which also drops that servo's torque as the firmware's shutdown does.
"""

from __future__ import annotations

import logging
import os
import random
import select
import threading
import tty
from dataclasses import dataclass, field, replace

from ..clock import Clock, MonotonicClock
from . import dynamixel_protocol as proto
from .dynamixel_plant import JointPlant
from .dynamixel_table import FIRMWARE_VERSION, GOAL_POSITION, MODEL_NUMBER, Measurement, ServoTable

log = logging.getLogger(__name__)

#: hardware error status bits (X-series)
HW_INPUT_VOLTAGE = 0x01
HW_OVERHEATING = 0x04
HW_MOTOR_ENCODER = 0x08
HW_ELECTRICAL_SHOCK = 0x10
HW_OVERLOAD = 0x20

#: a half-received packet is dropped after the line has been quiet this long (the servo's rx timeout)
RX_IDLE_RESET = 0.02


@dataclass(frozen=True)
class WireFaults:
    """What is wrong with the wire now; the default is a healthy bus.

    ``garbage_rate`` / ``crc_error_rate`` are per-reply probabilities (1.0: every
    reply), drawn from the emulator's seeded generator so runs repeat.
    """

    garbage_rate: float = 0.0
    garbage_bytes: int = 8
    crc_error_rate: float = 0.0
    absent: frozenset[int] = field(default_factory=frozenset)
    latency: float = 0.0

    def __post_init__(self) -> None:
        for name in ("garbage_rate", "crc_error_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {v!r}")
        if not 0 < self.garbage_bytes <= 256:
            raise ValueError(f"garbage_bytes must be 1..256, got {self.garbage_bytes!r}")
        if not 0.0 <= self.latency <= 5.0:
            raise ValueError(f"latency must be 0..5 s, got {self.latency!r}")
        object.__setattr__(self, "absent", frozenset(int(i) for i in self.absent))


@dataclass
class EmulatorStats:
    """Counters a test or the harness reads to see what crossed the wire."""

    instructions: int = 0
    replies: int = 0
    sync_writes: int = 0
    sync_reads: int = 0
    bad_crc_in: int = 0
    dropped_bytes: int = 0
    corrupted_replies: int = 0
    garbage_sent: int = 0


class DynamixelEmulator:
    """Servos ``ids`` on a fresh pty, each backed by ``plant``; runs on its own thread once started.

    ``clock`` paces the added latency only (the wire is real time; use a
    monotonic clock). Use as a context manager, or ``start()`` / ``close()``.
    """

    def __init__(self, ids, plant: JointPlant, *, seed: int = 0, clock: Clock | None = None) -> None:
        ids = [int(i) for i in ids]
        if not ids or len(set(ids)) != len(ids) or not all(0 <= i <= proto.MAX_ID for i in ids):
            raise ValueError(f"ids must be distinct servo ids in 0..{proto.MAX_ID}, got {ids}")
        self.plant = plant
        self.clock = clock or MonotonicClock()
        self.tables = {i: ServoTable(i) for i in ids}
        self.stats = EmulatorStats()
        self._faults = WireFaults()
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        self._parser = proto.StreamParser()
        self._master, self._slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._wake_r, self._wake_w = os.pipe()
        self._thread: threading.Thread | None = None
        self._closing = False
        self._unplugged = False
        for i, table in self.tables.items():
            # at power-up a servo's goal is where it is, torque off
            table.put(GOAL_POSITION, table.ticks_at(plant.measure(i)[0]))
            self._tell_plant(i, table)

    # -- lifecycle -----------------------------------------------------------------------------

    def start(self) -> "DynamixelEmulator":
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="dynamixel-emulator", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and release the pty. Idempotent."""
        self._closing = True
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = -1

    def __enter__(self) -> "DynamixelEmulator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- faults --------------------------------------------------------------------------------

    @property
    def faults(self) -> WireFaults:
        return self._faults

    def set_faults(self, faults: WireFaults | None = None, **changes) -> WireFaults:
        """Replace the wire faults (``set_faults()`` heals the wire; keywords change single fields)."""
        with self._lock:
            self._faults = replace(faults or WireFaults(), **changes) if changes or faults else WireFaults()
            return self._faults

    def send_garbage(self, nbytes: int = 16) -> None:
        """Line noise now, outside any reply."""
        with self._lock:
            self._write(bytes(self._rng.randrange(256) for _ in range(nbytes)))
            self.stats.garbage_sent += nbytes

    def set_hardware_error(self, servo_id: int, bits: int) -> None:
        """Latch hardware error ``bits`` on ``servo_id`` (torque drops); 0 clears it (like a reboot would)."""
        with self._lock:
            table = self._table(servo_id)
            table.latch_hardware_error(bits)
            self._tell_plant(servo_id, table)

    def unplug(self) -> None:
        """Close the master end: the driver's next read or write fails as on a pulled USB cable."""
        with self._lock:
            self._unplugged = True
        self.close()

    # -- the thread ----------------------------------------------------------------------------

    def _run(self) -> None:
        while not self._closing:
            timeout = RX_IDLE_RESET if self._parser.pending else None
            try:
                ready, _, _ = select.select([self._master, self._wake_r], [], [], timeout)
            except (OSError, ValueError):
                return
            if self._closing:
                return
            if not ready:
                self._parser.reset()       # a partial packet went quiet: resynchronise
                self._sync_dropped()
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:
                # EIO: no slave end is open at the moment; wait for the driver to (re)open it
                if self._closing:
                    return
                select.select([self._wake_r], [], [], 0.01)
                continue
            for packet in self._parser.feed(data):
                try:
                    self._handle(packet)
                except Exception:       # never let one packet kill the bus
                    log.exception("dynamixel emulator: handling %r failed", packet)
            self._sync_dropped()

    def _sync_dropped(self) -> None:
        self.stats.dropped_bytes = self._parser.dropped_bytes
        self.stats.bad_crc_in = self._parser.crc_errors

    def _handle(self, p: proto.Packet) -> None:
        with self._lock:
            faults = self._faults
        self.stats.instructions += 1
        if not p.crc_ok:
            if p.servo_id in self.tables and p.servo_id not in faults.absent:
                self._reply(faults, [(p.servo_id, proto.ERR_CRC, b"")])
            return
        inst, params = p.instruction, p.params
        if inst == proto.INST_SYNC_WRITE:
            self.stats.sync_writes += 1
            self._sync_write(params)
            return
        if inst == proto.INST_BULK_WRITE:
            self._bulk_write(params)
            return
        if inst == proto.INST_SYNC_READ:
            self.stats.sync_reads += 1
            self._reply(faults, self._sync_read(params, faults))
            return
        if inst == proto.INST_BULK_READ:
            self._reply(faults, self._bulk_read(params, faults))
            return
        if p.servo_id == proto.BROADCAST_ID:
            if inst == proto.INST_PING:
                self._reply(faults, [self._ping(i) for i in sorted(self.tables) if i not in faults.absent])
            elif inst == proto.INST_WRITE:
                for i in self.tables:
                    self._write_field(i, params)
            return
        if p.servo_id not in self.tables or p.servo_id in faults.absent:
            return
        i = p.servo_id
        if inst == proto.INST_PING:
            self._reply(faults, [self._ping(i)])
        elif inst == proto.INST_READ:
            if len(params) != 4:
                self._reply(faults, [(i, proto.ERR_DATA_LENGTH, b"")])
                return
            addr, size = _u16(params, 0), _u16(params, 2)
            self._reply(faults, [self._read(i, addr, size)])
        elif inst == proto.INST_WRITE:
            self._reply(faults, [(i, self._write_field(i, params), b"")])
        elif inst == proto.INST_REBOOT:
            self._reply(faults, [(i, proto.ERR_NONE, b"")])
            self.set_hardware_error(i, 0)
            with self._lock:
                self.tables[i].put((64, 1), 0)
                self._tell_plant(i, self.tables[i])
        else:
            self._reply(faults, [(i, proto.ERR_INSTRUCTION, b"")])

    # -- instructions --------------------------------------------------------------------------

    def _ping(self, i: int) -> tuple[int, int, bytes]:
        t = self.tables[i]
        data = t.get(MODEL_NUMBER).to_bytes(2, "little") + bytes([t.get(FIRMWARE_VERSION)])
        return i, proto.ERR_NONE, data

    def _read(self, i: int, addr: int, size: int) -> tuple[int, int, bytes]:
        pos, vel, cur = self.plant.measure(i)
        with self._lock:
            error, data = self.tables[i].read(addr, size, Measurement(pos, vel, cur))
        return i, error, data

    def _write_field(self, i: int, params: bytes) -> int:
        if len(params) < 3:
            return proto.ERR_DATA_LENGTH
        with self._lock:
            table = self.tables[i]
            error, moved = table.write(_u16(params, 0), params[2:])
            if moved:
                self._tell_plant(i, table)
        return error

    def _sync_write(self, params: bytes) -> None:
        if len(params) < 4:
            return
        addr, size = _u16(params, 0), _u16(params, 2)
        body = params[4:]
        if size < 1 or len(body) % (size + 1):
            return
        for k in range(0, len(body), size + 1):
            i = body[k]
            if i in self.tables:
                self._write_field(i, addr.to_bytes(2, "little") + body[k + 1:k + 1 + size])

    def _bulk_write(self, params: bytes) -> None:
        k = 0
        while k + 5 <= len(params):
            i, addr, size = params[k], _u16(params, k + 1), _u16(params, k + 3)
            data = params[k + 5:k + 5 + size]
            if len(data) != size:
                return
            if i in self.tables:
                self._write_field(i, addr.to_bytes(2, "little") + data)
            k += 5 + size

    def _sync_read(self, params: bytes, faults: WireFaults) -> list[tuple[int, int, bytes]]:
        if len(params) < 5:
            return []
        addr, size = _u16(params, 0), _u16(params, 2)
        return [self._read(i, addr, size) for i in params[4:]
                if i in self.tables and i not in faults.absent]

    def _bulk_read(self, params: bytes, faults: WireFaults) -> list[tuple[int, int, bytes]]:
        out = []
        for k in range(0, len(params) - 4, 5):
            i, addr, size = params[k], _u16(params, k + 1), _u16(params, k + 3)
            if i in self.tables and i not in faults.absent:
                out.append(self._read(i, addr, size))
        return out

    # -- replies -------------------------------------------------------------------------------

    def _reply(self, faults: WireFaults, replies: list[tuple[int, int, bytes]]) -> None:
        if not replies:
            return
        if faults.latency > 0:
            self.clock.sleep_until(self.clock.now() + faults.latency)
        out = bytearray()
        with self._lock:
            for i, error, data in replies:
                if self.tables[i].hardware_error:
                    error |= proto.ERR_ALERT
                packet = bytearray(proto.status(i, error, data))
                if faults.garbage_rate and self._rng.random() < faults.garbage_rate:
                    noise = bytes(self._rng.randrange(256) for _ in range(faults.garbage_bytes))
                    out += noise.replace(b"\xff\xff\xfd", b"\xff\xfe\xfd")  # noise, never a header
                    self.stats.garbage_sent += len(noise)
                if faults.crc_error_rate and self._rng.random() < faults.crc_error_rate:
                    packet[-1] ^= 0x5A
                    self.stats.corrupted_replies += 1
                out += packet
                self.stats.replies += 1
            self._write(bytes(out))

    def _write(self, data: bytes) -> None:
        if self._master < 0:
            return
        try:
            os.write(self._master, data)
        except OSError:
            pass  # nobody on the slave end: the bytes fall on the floor, as on a real line

    # -- plant ---------------------------------------------------------------------------------

    def _table(self, servo_id: int) -> ServoTable:
        try:
            return self.tables[servo_id]
        except KeyError:
            raise ValueError(f"no emulated servo with id {servo_id}; ids are "
                             f"{', '.join(map(str, sorted(self.tables)))}") from None

    def _tell_plant(self, i: int, table: ServoTable) -> None:
        self.plant.command(i, table.goal_rad(), table.profile_velocity(), table.profile_acceleration(),
                           table.torque_on)


def _u16(b: bytes, at: int) -> int:
    return b[at] | (b[at + 1] << 8)
